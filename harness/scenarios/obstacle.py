"""`obstacle`: a retractor in the path of a probing motion; pause, back-off, the operator
removes it and chooses a recovery kind (paper section 2.0).

The ball probe runs a straight line across the femur block at `probe_speed_m_s`; a soft-tissue
retractor blade (a plant contact primitive of stiffness `stiffness_n_per_m`) stands across
the line.  The tool meets it, the force passes the pause threshold, the PC freezes the motion
and backs off automatically, then the operator takes the retractor away (`op.remove`) and
recovers with `recovery` = 1 (continue), 2 (move away, return to the interruption point,
resume) or 3 (move away, continue to the destination from there).  With `rigid = true` the
blade is held rigidly (`rigid_stiffness_n_per_m`): the force passes the stop threshold, the
Safety Processor opens the relay; the operator's power-on press does nothing while the force
is above the stop threshold, so the operator removes the blade, presses again, acknowledges
the fault and recovers the same way.

Metrics, from the plant's true tip: where the motion was interrupted (the tip when the
set-points froze on the wire), the tip's distance from that point when the interrupted motion
resumed (kinds 1 and 2), its closest approach to it after moving away (kind 3), and the end
error against the line's destination.
"""

from __future__ import annotations

from collections.abc import Generator
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import simpy

from firmware.commands import ClearPause, FaultReset, MoveLinear, ServoOff, ServoOn
from firmware.recovery import KINDS, Recover
from harness.latency import SetpointTap, Tick, upward_crossings
from harness.scenarios import register
from harness.scenarios.base import Operator, Scenario
from plant.workspace import retractor

YAW = 1.70  # tool yaw along the line (as in the `move` scenario's lines)
ABOVE = (0.56, 0.06, 0.18, YAW, 0.0)
START = (0.56, 0.06, 0.13, YAW, 0.0)
DEST = (0.56, -0.06, 0.13, YAW, 0.0)
# Rigid variant: probing down onto the bone through the blade's top edge (z 0.15), along the
# tool's axis, where the end-effector is stiff (the shaft's bending makes it soft sideways).
ABOVE_RIGID = (0.56, 0.0, 0.18, YAW, 0.0)
DEST_RIGID = (0.56, 0.0, 0.105, YAW, 0.0)
AWAY_DZ_M = 0.03  # kinds 2 and 3: the operator lifts the tool this much before correcting
BLADE_CENTRE = (0.56, 0.0, 0.13)
BLADE_HALF = (0.03, 0.002, 0.02)
SETTLE_S = 0.3


@dataclass(frozen=True)
class ObstacleParams:
    """`--set scenario.KEY=VALUE` of the obstacle scenario."""

    recovery: int = 1  # the operator's recovery kind, 1 | 2 | 3
    rigid: bool = False  # a rigidly held blade: the stop threshold trips instead
    stiffness_n_per_m: float = 2.0e4  # soft tissue holding the blade
    rigid_stiffness_n_per_m: float = 2.0e6
    probe_speed_m_s: float = 0.02
    # The rigid blade is met along the tool axis at this speed: the impact force is about
    # v sqrt(k m) (the Z slide's 6 kg on its ~1e6 N/m ball screw in series with the stiff
    # blade), ~120 N at 0.05 m/s: it passes the stop threshold within a few milliseconds,
    # before the PC's 18.2 ms loop can freeze the motion.
    impact_speed_m_s: float = 0.05

    def __post_init__(self) -> None:
        if self.recovery not in KINDS:
            raise ValueError(f"recovery must be one of {', '.join(map(str, KINDS))}")
        if self.stiffness_n_per_m <= 0 or self.rigid_stiffness_n_per_m <= 0:
            raise ValueError("stiffness must be > 0")
        if not (0 < self.probe_speed_m_s <= 0.1 and 0 < self.impact_speed_m_s <= 0.1):
            raise ValueError("probe_speed_m_s and impact_speed_m_s must be in (0, 0.1]")


@register
class ObstacleScenario(Scenario):
    name = "obstacle"
    summary = ("a retractor in the path of a probing line: pause, automatic back-off, removal, "
               "recovery kind 1|2|3 (scenario.recovery); scenario.rigid=true trips the stop")
    Params = ObstacleParams

    def configure(self, cfg: Any) -> Any:
        # Ground truth every servo tick: the latencies are measured from it.
        return replace(cfg, probes=replace(cfg.probes, truth_every_ticks=1))

    def script(self, op: Operator) -> Generator[simpy.Event, Any, None]:
        p: ObstacleParams = self.params
        self.tap = SetpointTap(op.system.cfg.bus.epoch_ns)
        op.system.bus.add_listener(self.tap)
        _probe_rigid_tip(op.system)
        op.phase("boot")
        yield from op.wait_event("nmt_start", timeout_s=5.0)
        yield op.wait(0.2)
        op.place(retractor(centre_m=BLADE_CENTRE, half_size_m=BLADE_HALF,
                           stiffness_n_per_m=(p.rigid_stiffness_n_per_m if p.rigid
                                              else p.stiffness_n_per_m)))
        op.phase("power_on")
        op.press_power_button()
        yield from op.wait_event("power_on", timeout_s=1.0)
        yield from _do(op, ServoOn(), 5.0)
        op.phase("approach")
        for pose in (ABOVE_RIGID,) if p.rigid else (ABOVE, START):
            yield from _do(op, MoveLinear(pose, speed_m_s=0.1), 30.0)
        yield op.wait(SETTLE_S)
        op.phase("probe")
        op.command(MoveLinear(DEST_RIGID, speed_m_s=p.impact_speed_m_s) if p.rigid
                   else MoveLinear(DEST, speed_m_s=p.probe_speed_m_s))
        if p.rigid:
            yield from op.wait_event("relay_open", source="relay", timeout_s=30.0)
            op.phase("stopped")
            yield op.wait(0.02)
            op.press_power_button()  # refused while the force is above the stop threshold
            yield op.wait(0.5)
            op.remove("retractor")
            yield op.wait(0.2)
            op.press_power_button()
            yield from op.wait_event("power_on", timeout_s=1.0)
            yield from _do(op, FaultReset(), 5.0)
            yield from _do(op, ClearPause(), 5.0)  # the pause the impact latched, too
            yield from _do(op, ServoOn(), 5.0)
        else:
            yield from op.wait_event("pause", timeout_s=30.0)
            op.phase("paused")
            yield from op.wait_event("backoff_done", timeout_s=10.0)
        op.phase("recovery")
        if p.recovery in (2, 3):
            yield from _do(op, ClearPause(), 5.0)
            yield from _do(op, MoveLinear(_lifted(op), speed_m_s=0.02), 30.0)
        if not p.rigid:
            op.remove("retractor")
        yield op.wait(SETTLE_S)
        op.command(Recover(p.recovery))
        yield from op.wait_event("recovery_done", timeout_s=60.0)
        yield op.wait(SETTLE_S)
        op.phase("power_off")
        yield from _do(op, ServoOff(), 5.0)
        op.press_stop_button()
        yield from op.wait_event("relay_open", timeout_s=1.0)
        yield op.wait(0.2)

    def metrics(self, system: Any) -> dict[str, Any]:
        return recovery_metrics(system, self.tap.finish(),
                                DEST_RIGID if self.params.rigid else DEST)


def _do(op: Operator, command: Any, timeout_s: float) -> Generator[simpy.Event, Any, None]:
    """Type a command and wait for its verb to finish (done or failed)."""
    op.command(command)
    while True:
        ev = yield from op.wait_event("verb_done", source="PC", timeout_s=timeout_s)
        if ev.details.get("verb") == command.verb:
            return


def _lifted(op: Operator) -> tuple[float, ...]:
    """The operator's 'move away': straight up from where the tool truly is."""
    tr = op.system.truth()
    x, y, z = (float(v) for v in tr.tip_m)
    return (x, y, z + AWAY_DZ_M, float(tr.yaw_rad), float(tr.pitch_rad))


def _probe_rigid_tip(system: Any) -> None:
    """Probe `truth.tip_rigid_{x,y,z}_m` at every ACC1 servo tick: the true tool point without
    the end-effector's elastic deflection (the probe shaft bends by ~1 mm under the pause
    force), the point a recovery must come back to."""
    rec = system.probes.record

    def sample() -> None:
        tr = system.truth()
        t = system.env.now
        for c, v in zip("xyz", tr.tip_rigid_m, strict=True):
            rec(f"truth.tip_rigid_{c}_m", t, float(v))

    system.accs[0].tick_hooks.append(sample)


def recovery_metrics(system: Any, ticks: list[Tick], dest: tuple[float, ...]
                     ) -> dict[str, Any]:
    """Tip positions (mm) around the recovery, from the plant's truth, the wire and the
    operator's side: the interruption point is the true rigid tip (without the tool's elastic
    deflection) at the first RT tick whose set-points froze on the wire after the true force
    first passed the pause threshold; the recovery starts when the operator typed `Recover`."""
    out: dict[str, Any] = {}
    t, x = system.probes.series("truth.tip_x_m")
    tip = np.column_stack([x] + [system.probes.series(f"truth.tip_{c}_m")[1] for c in "yz"])
    out["end_error_mm"] = float(np.linalg.norm(tip[-1] - np.asarray(dest[:3])) * 1e3)
    tf, f = system.probes.series("truth.force_n")
    cross = upward_crossings(tf, f, system.cfg.pc.firmware.pause_threshold_n)
    rec = [e.t_ns for e in system.events.events
           if e.kind == "command" and e.details.get("command") == "Recover"]
    if not cross or not rec or "truth.tip_rigid_x_m" not in system.probes.names:
        return out
    frozen = next((k.last_setpoint_ns for j, k in enumerate(ticks)
                   if j and k.sync_ns > cross[0] and k.setpoints == ticks[j - 1].setpoints),
                  None)
    if frozen is None:
        return out
    tr, xr = system.probes.series("truth.tip_rigid_x_m")
    rigid = np.column_stack([xr] + [system.probes.series(f"truth.tip_rigid_{c}_m")[1]
                                    for c in "yz"])
    i = min(int(np.searchsorted(tr, frozen)), len(tr) - 1)
    out["interruption_point_mm"] = [float(v * 1e3) for v in rigid[i]]
    d = np.linalg.norm(rigid[tr >= rec[0]] - rigid[i], axis=1) * 1e3
    out["closest_to_interruption_after_recover_mm"] = float(d.min())
    return out
