"""What a scenario is, and the operator's controls a scenario script drives."""

from __future__ import annotations

from collections.abc import Generator
from dataclasses import dataclass
from typing import Any, ClassVar

import simpy

from emulator.clock import NS_PER_S, ns
from emulator.probes import Event
from firmware.toolchange import ChangeTool


class ScenarioTimeout(Exception):
    """A scenario waited for an event that did not come in time."""


class Operator:
    """The people around the robot, as a scenario script sees them: the power-on button, the
    pendant (commands to the PC), and the clock on the wall.  Only wires: no firmware state."""

    def __init__(self, system: Any) -> None:
        self.system = system
        self.env: simpy.Environment = system.env
        self._waiters: list[tuple[tuple[str, ...], str | None, simpy.Event]] = []
        system.events.subscribers.append(self._on_event)
        # The work cell as set up (and what the operator places on purpose): anything else
        # in it later is an object left in the robot's way (`clear_away`).
        self._set_up: set[str] = set(system.plant.workspace.primitives)
        # How many times the surgeon recovers a force pause of one step (`steps.run`: back-off,
        # the way cleared, `Recover(1)`) before giving the step up; 0: a pause fails the step.
        self.pause_recoveries = 0

    def _on_event(self, ev: Event) -> None:
        keep = []
        for kinds, source, sim_ev in self._waiters:
            if ev.kind in kinds and (source is None or ev.source == source):
                if not sim_ev.triggered:
                    sim_ev.succeed(ev)
            else:
                keep.append((kinds, source, sim_ev))
        self._waiters = keep

    def wait(self, seconds: float) -> simpy.Event:
        return self.env.timeout(ns(seconds))

    def phase(self, name: str) -> None:
        """Mark a scenario phase (fault triggers and reports refer to it)."""
        self.system.events.add(self.env.now, "scenario", "phase", {"name": name})

    def press_power_button(self) -> None:
        self.system.relay.press_button()

    def press_stop_button(self) -> None:
        """The operator's power-off button: breaks the relay coil circuit."""
        self.system.events.add(self.env.now, "operator.stop", "button", {})
        self.system.relay.press_stop()

    def place(self, prim: Any, probe_only: bool = False) -> None:
        """Put an object (a plant contact primitive, e.g. a retractor) into the work cell."""
        self.system.events.add(self.env.now, "operator", "place", {"name": prim.name})
        self._set_up.add(prim.name)
        self.system.plant_clock.sync().add_primitive(prim, probe_only)

    def remove(self, name: str) -> None:
        """Take an object out of the work cell by its name (the surgeon moves a retractor)."""
        self.system.events.add(self.env.now, "operator", "remove", {"name": name})
        self.system.plant_clock.sync().remove_primitive(name)

    def clear_away(self) -> list[str]:
        """The surgeon looks where the robot stopped and takes out of the work cell every
        object that is not part of the set-up (a retractor left in the robot's way); returns
        their names."""
        foreign = sorted(set(self.system.plant.workspace.primitives) - self._set_up)
        for name in foreign:
            self.remove(name)
        return foreign

    def mount_tool(self, name: str) -> ChangeTool:
        """Take the tool off the flange and mount tool `name` (plant); returns the pendant's
        `ChangeTool` that selects it (the catalogue's nominal offset: the PC keeps its
        calibration), for the script to type (`Operator.do` or `steps.run`)."""
        spec = self.system.cfg.plant.tool(name)
        self.system.events.add(self.env.now, "operator", "tool_mounted", {"tool": name})
        self.system.plant.select_tool(name)
        return ChangeTool(name, tuple(float(v) for v in spec.offset_m))

    def command(self, cmd: Any) -> None:
        """Type a command on the pendant; the PC picks it up at its next real-time tick."""
        self.system.events.add(self.env.now, "operator", "command",
                               {"command": type(cmd).__name__, "args": repr(cmd)})
        self.system.pc.pendant.append(cmd)

    def hand_to(self, point_m: tuple[float, float, float] | None,
                stiffness_n_per_m: float | None = None) -> None:
        """The surgeon's hand grabs the tool and pulls its tip towards `point_m` (base frame)
        as the plant's spring-damper hand model (plant.hand); None lets go."""
        plant = self.system.plant_clock.sync()
        if point_m is None:
            plant.set_hand(False)
        else:
            plant.set_hand(True, tuple(point_m), stiffness_n_per_m=stiffness_n_per_m)
        self.system.events.add(self.env.now, "operator.hand", "hand",
                               {"target_m": None if point_m is None else list(point_m)})

    def hand_push(self, force_n: tuple[float, float, float]) -> None:
        """The surgeon's hand pushes the tool with a steady force (base frame, N); zeros let
        go.  (A hand held still against the tool, as a force rather than a spring.)"""
        self.system.plant_clock.sync().set_tool_force(tuple(force_n))
        self.system.events.add(self.env.now, "operator.hand", "push",
                               {"force_n": list(force_n)})

    def place_extender(self, pin_index: int) -> None:
        """Put the pin extender in a pin's socket (a rod along the pin's axis)."""
        from plant.workspace import pin_extender

        plant = self.system.plant_clock.sync()
        pin = plant.workspace.pins[pin_index]
        prim = pin_extender(plant.cfg, pin)
        self._set_up.add(prim.name)
        plant.add_primitive(prim)
        self.system.events.add(self.env.now, "operator", "extender", {"pin": pin_index})

    def remove_extender(self, pin_index: int) -> None:
        plant = self.system.plant_clock.sync()
        plant.remove_primitive(f"extender_{plant.workspace.pins[pin_index].name}")
        self.system.events.add(self.env.now, "operator", "extender_removed",
                               {"pin": pin_index})

    def teach(self) -> None:
        """The pendant's teach button: the PC records the current pose."""
        from firmware.commands import Teach

        self.command(Teach())

    def do(self, cmd: Any, timeout_s: float = 60.0) -> Generator[simpy.Event, Any, Event]:
        """Type a command and wait until the PC reports its verb done, failed or rejected,
        or a force pause; returns that event (kind `verb_done`, `verb_failed`,
        `command_rejected` or `pause`).

        Only this command's own reports count (another verb's, e.g. the automatic back-off's
        `verb_done`, is not its end).  A pause ends the wait: the PC drops the running verb
        without a report of it, so nothing else would come."""
        verb, name = getattr(cmd, "verb", ""), type(cmd).__name__
        deadline_ns = self.env.now + ns(timeout_s)
        self.command(cmd)
        while True:
            ev = yield from self.wait_event(
                ("verb_done", "verb_failed", "command_rejected", "pause"), "PC",
                max(0, deadline_ns - self.env.now) / NS_PER_S)
            if (ev.kind == "pause" or ev.details.get("verb") == verb
                    or (ev.kind == "command_rejected" and ev.details.get("command") == name)):
                return ev

    def wait_event(self, kind: str | tuple[str, ...], source: str | None = None,
                   timeout_s: float = 60.0) -> Generator[simpy.Event, Any, Event]:
        """Wait (inside a script: `ev = yield from op.wait_event(...)`) for a logged event
        of `kind` (or of any of several kinds)."""
        sim_ev = self.env.event()
        kinds = (kind,) if isinstance(kind, str) else tuple(kind)
        self._waiters.append((kinds, source, sim_ev))
        timer = self.env.timeout(ns(timeout_s))
        result = yield sim_ev | timer
        if sim_ev not in result:
            raise ScenarioTimeout(f"no {kind!r} event from {source or 'any node'} "
                                  f"within {timeout_s} s")
        return result[sim_ev]


@dataclass(frozen=True)
class NoParams:
    """A scenario without parameters."""


class Scenario:
    """A built-in or plug-in scenario: configuration tweaks, a script, and its metrics.

    `Params` is the scenario's own frozen dataclass of parameters (validated in its
    `__post_init__`); `--set scenario.KEY=VALUE` addresses it and `robodoc-emu scenarios
    --params NAME` lists it.
    """

    name: ClassVar[str] = ""
    summary: ClassVar[str] = ""
    Params: ClassVar[type] = NoParams

    def __init__(self, params: Any = None) -> None:
        self.params = params if params is not None else self.Params()
    # The phases the script marks, in order (fault triggers may name them; empty: not declared,
    # any name is accepted) and roughly how long the scenario runs with default settings
    # (a fault triggered later is rejected; None: not declared).
    phases: ClassVar[tuple[str, ...]] = ()
    duration_s: ClassVar[float | None] = None
    # A script that cannot go on after a safe stop (the rail dropped without the operator)
    # ends the run this long after it, enough for the oracles to see the arm come to rest;
    # None: the script handles a safe stop itself (recovery) and runs to its end.
    observe_after_stop_s: ClassVar[float | None] = None

    def configure(self, cfg: Any) -> Any:
        """Scenario defaults applied before the user's overrides (tool, environment ...)."""
        return cfg

    def check(self, cfg: Any) -> None:
        """Reject a configuration this scenario cannot run (ValueError naming the key)."""

    def script(self, op: Operator) -> Generator[simpy.Event, Any, None]:
        """The SimPy process that drives the run; returning ends the run."""
        raise NotImplementedError

    def write_files(self, system: Any, out_dir: Any) -> dict[str, str]:
        """Extra files of the run (name -> file name in out_dir); none by default."""
        return {}

    def plots(self, system: Any, out_dir: Any) -> dict[str, str]:
        """The scenario's own figures for `run --plot` ({figure: file name})."""
        return {}

    def metrics(self, system: Any) -> dict[str, Any]:
        """Scenario metrics from the plant's ground truth and the recorded probes."""
        return {}

    def overcut_mm(self, system: Any) -> float | None:
        """How far (mm) the true tool left the path or cavity this scenario planned for it, from
        ground truth, also for a run that stopped early; None if it plans none.  The oracles
        call a run whose tool left it by more than their tolerance a hazard."""
        return None

    def undercut_mm(self, system: Any) -> float | None:
        """How deep (mm) bone the scenario planned to remove is still there (the plant's swept
        volume against the plan, ground truth); None if it plans no cut.  The oracles call a
        run whose PC reported the cut done with more left than their tolerance a hazard."""
        return None
