"""What a scenario is, and the operator's controls a scenario script drives."""

from __future__ import annotations

from collections.abc import Generator
from typing import Any, ClassVar

import simpy

from emulator.clock import ns
from emulator.probes import Event


class ScenarioTimeout(Exception):
    """A scenario waited for an event that did not come in time."""


class Operator:
    """The people around the robot, as a scenario script sees them: the power-on button, the
    pendant (commands to the PC), and the clock on the wall.  Only wires: no firmware state."""

    def __init__(self, system: Any) -> None:
        self.system = system
        self.env: simpy.Environment = system.env
        self._waiters: list[tuple[str, str | None, simpy.Event]] = []
        system.events.subscribers.append(self._on_event)

    def _on_event(self, ev: Event) -> None:
        keep = []
        for kind, source, sim_ev in self._waiters:
            if ev.kind == kind and (source is None or ev.source == source):
                if not sim_ev.triggered:
                    sim_ev.succeed(ev)
            else:
                keep.append((kind, source, sim_ev))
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

    def command(self, cmd: Any) -> None:
        """Type a command on the pendant; the PC picks it up at its next real-time tick."""
        self.system.events.add(self.env.now, "operator", "command",
                               {"command": type(cmd).__name__, "args": repr(cmd)})
        self.system.pc.pendant.append(cmd)

    def wait_event(self, kind: str, source: str | None = None,
                   timeout_s: float = 60.0) -> Generator[simpy.Event, Any, Event]:
        """Wait (inside a script: `ev = yield from op.wait_event(...)`) for a logged event."""
        sim_ev = self.env.event()
        self._waiters.append((kind, source, sim_ev))
        timer = self.env.timeout(ns(timeout_s))
        result = yield sim_ev | timer
        if sim_ev not in result:
            raise ScenarioTimeout(f"no {kind!r} event from {source or 'any node'} "
                                  f"within {timeout_s} s")
        return result[sim_ev]


class Scenario:
    """A built-in or plug-in scenario: configuration tweaks, a script, and its metrics."""

    name: ClassVar[str] = ""
    summary: ClassVar[str] = ""
    # The phases the script marks, in order (fault triggers may name them; empty: not declared,
    # any name is accepted) and roughly how long the scenario runs with default settings
    # (a fault triggered later is rejected; None: not declared).
    phases: ClassVar[tuple[str, ...]] = ()
    duration_s: ClassVar[float | None] = None

    def configure(self, cfg: Any) -> Any:
        """Scenario defaults applied before the user's overrides (tool, environment ...)."""
        return cfg

    def script(self, op: Operator) -> Generator[simpy.Event, Any, None]:
        """The SimPy process that drives the run; returning ends the run."""
        raise NotImplementedError

    def metrics(self, system: Any) -> dict[str, Any]:
        """Scenario metrics from the plant's ground truth and the recorded probes."""
        return {}

    def overcut_mm(self, system: Any) -> float | None:
        """How far (mm) the true tool left the path or cavity this scenario planned for it, from
        ground truth, also for a run that stopped early; None if it plans none.  The oracles
        call a run whose tool left it by more than their tolerance a hazard."""
        return None
