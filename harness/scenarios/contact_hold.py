"""`contact-hold`: damping force control (fcomply) held in contact on the calibration post's
top, then the force pause and the force stop provoked on purpose.  The scenario of timing
studies (`robodoc-emu jitter`): short, and every metric from the plant's truth and the wires.

Script: boot, power, a straight move to above the post (judged as line tracking), tare,
guarded move down to contact, `fcomply` pushing `force_n` for `hold_s` (force oscillation
judged on the true contact force after `settle_s`), `fcomply` towards `pause_force_n` (above
the SP's pause threshold: the PC must pause), clear the pause, pause check off, `fcomply`
towards `stop_force_n` (above the SP's stop threshold: the relay must open).  Both reaction
latencies are judged from the true force crossing the thresholds.
"""

from __future__ import annotations

from collections.abc import Generator
from dataclasses import dataclass
from typing import Any

import numpy as np
import simpy

from firmware import kinematics as kin
from firmware.commands import (
    ClearPause,
    FComply,
    GuardedMove,
    MoveJoint,
    SetPauseThreshold,
    Tare,
)
from harness.scenarios import register
from harness.scenarios.base import Operator, Scenario, ScenarioTimeout
from harness.scenarios.move import point_segment_distance
from harness.scenarios.point_of_contact import post_geometry
from harness.scenarios.steps import (
    HOME_Q,
    StepFailed,
    failures,
    move_to,
    power_up,
    run,
    shut_down,
)


@dataclass(frozen=True)
class ContactHoldParams:
    """gain_m_s_per_n: fcomply's z gain K ((m/s)/N); force_n: force held on the post (N);
    hold_s / settle_s: length of the hold and the part of it not judged (s); pause_force_n:
    stop_force_n: targets of the provoked pause and stop (N, above the SP's pause and stop
    thresholds, below harm); ramp_gain_m_s_per_n: gain of those two pushes."""

    gain_m_s_per_n: float = 2e-5
    force_n: float = 10.0
    hold_s: float = 2.0
    settle_s: float = 0.5
    pause_force_n: float = 60.0
    stop_force_n: float = 95.0
    ramp_gain_m_s_per_n: float = 2e-5

    def __post_init__(self) -> None:
        if not 0.0 < self.gain_m_s_per_n <= 1e-2:
            raise ValueError("gain_m_s_per_n: must be in (0, 0.01] (m/s)/N")
        if not 1.0 <= self.force_n <= 40.0:
            raise ValueError("force_n: must be in [1, 40] N (below the pause threshold)")
        if not 0.0 <= self.settle_s < self.hold_s <= 30.0:
            raise ValueError("settle_s, hold_s: need 0 <= settle_s < hold_s <= 30 s")
        if not 44.5 < self.pause_force_n < self.stop_force_n < 100.0:
            raise ValueError("pause_force_n, stop_force_n: need 44.5 < pause < stop < 100 N "
                             "(above the SP's thresholds, below harm)")
        if not 0.0 < self.ramp_gain_m_s_per_n <= 1e-3:
            raise ValueError("ramp_gain_m_s_per_n: must be in (0, 0.001] (m/s)/N")


def _z_push(force_n: float, gain: float, duration_s: float) -> FComply:
    """fcomply on z only: push `force_n` down on the surface."""
    return FComply(frame="world", force_n=(0.0, 0.0, -force_n, 0.0, 0.0, 0.0),
                   gains=(0.0, 0.0, gain, 0.0, 0.0, 0.0),
                   deadband=(0.0, 0.0, 0.0, 0.0, 0.0, 0.0), duration_s=duration_s)


@register
class ContactHoldScenario(Scenario):
    name = "contact-hold"
    summary = ("fcomply held on the post top, then a provoked force pause and force stop "
               "(about 9 s simulated: timing studies); metrics: true force oscillation, tracking, "
               "pause/stop reaction latency")
    Params = ContactHoldParams
    phases = ("boot", "power_on", "approach", "hold", "pause", "stop", "home", "power_off")
    duration_s = 12.0

    def configure(self, cfg: Any) -> Any:
        from dataclasses import replace

        # Truth at every ACC1 servo tick (1 kHz): reaction latencies to the millisecond.
        return replace(cfg, probes=replace(cfg.probes, truth_every_ticks=1))

    def targets(self, cfg: Any) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """(above the post, just above its top) as (x, y, z, yaw, pitch) of the tool point."""
        axis, _radius, top = post_geometry(cfg)
        r = cfg.plant.tool("ball_probe").radius_m
        return ((*axis, top + r + 0.03, 0.0, 0.0), (*axis, top + r + 0.002, 0.0, 0.0))

    def script(self, op: Operator) -> Generator[simpy.Event, Any, None]:
        p = self.params
        above, hover = self.targets(op.system.cfg)
        try:
            yield from power_up(op)
            # a joint move to above the post (fast), then the judged straight line
            q_above = kin.ik(tuple(above), op.system.cfg.pc.firmware.kin, HOME_Q)
            yield from run(op, MoveJoint(q_above, speed_fraction=1.0), 30.0)
            op.phase("approach")
            yield from move_to(op, hover, 0.02)
            yield from run(op, Tare(), 10.0)
            yield from run(op, GuardedMove(direction=(0.0, 0.0, -1.0), threshold_n=3.0,
                                           max_distance_m=0.005), 30.0)
            op.phase("hold")
            yield from run(op, _z_push(p.force_n, p.gain_m_s_per_n, p.hold_s), 30.0)
            op.phase("pause")
            # the verb is aborted by the pause (no verb_done): wait for the pause itself
            op.command(_z_push(p.pause_force_n, p.ramp_gain_m_s_per_n, 3.0))
            yield from op.wait_event("pause", source="PC", timeout_s=5.0)
            yield op.wait(0.3)
            # pause check off first: the force may still be above the pause threshold
            yield from run(op, SetPauseThreshold(check_enabled=False), 5.0)
            yield from op.do(ClearPause(), 5.0)
            op.phase("stop")
            # above the SP's stop threshold (below harm): the SP must open the relay
            op.command(_z_push(p.stop_force_n, p.ramp_gain_m_s_per_n, 3.0))
            yield from op.wait_event("relay_open", source="relay", timeout_s=5.0)
            yield op.wait(0.3)
            # motor power is off and the PC in its fault state: the operator powers down
            op.phase("power_off")
            op.press_stop_button()
            yield op.wait(0.2)
            return
        except ScenarioTimeout:
            pass  # no pause or no stop: its latency is missing from the metrics
        except StepFailed:
            pass  # metrics list the failure; shut down as an operator would
        yield from shut_down(op)

    def metrics(self, system: Any) -> dict[str, Any]:
        return contact_hold_metrics(system, self)


def _phase_window(system: Any, name: str) -> tuple[int, int] | None:
    """[start, end) in ns of a scenario phase (end: the next phase)."""
    marks = [(e.t_ns, e.details.get("name")) for e in system.events.events
             if e.source == "scenario" and e.kind == "phase"]
    for i, (t, n) in enumerate(marks):
        if n == name:
            return t, marks[i + 1][0] if i + 1 < len(marks) else 2 ** 62
    return None


def _crossing_ns(t: np.ndarray, f: np.ndarray, level: float, t0: int, t1: int) -> int | None:
    """First instant in [t0, t1) the true force reaches `level`."""
    sel = np.flatnonzero((t >= t0) & (t < t1) & (f >= level))
    return int(t[sel[0]]) if sel.size else None


SETTLE_BAND_N = 1.0  # settled: the true force within this of the commanded force from then on


def hold_force_metrics(t: np.ndarray, f: np.ndarray, start_ns: int, settle_ns: int,
                       end_ns: int, force_n: float) -> dict[str, float]:
    """Force metrics of a hold on the true force `f` (N) sampled at `t` (ns), the hold being
    [start_ns, end_ns) with the commanded `force_n`.

    `force_settle_s`: from the start to the end of the last sample outside +-SETTLE_BAND_N of
    the commanded force (the whole hold when it ends outside: it never settled); it holds the
    start's transients (contact, Z stick-slip, docs/jitter.md).  The oscillation metrics are
    over [start + settle_ns, end) only, so that they judge the loop's steady behaviour:
    `force_osc_rms_n` / `force_osc_peak_n` (RMS and peak of the deviation from the window's
    mean), `force_mean_n`, `force_error_n` (mean minus commanded)."""
    out: dict[str, float] = {}
    sel = (t >= start_ns) & (t < end_ns)
    if not sel.any():
        return out
    th, fh = t[sel], f[sel]
    outside = np.flatnonzero(np.abs(fh - force_n) > SETTLE_BAND_N)
    if outside.size == 0:
        out["force_settle_s"] = 0.0
    else:
        k = outside[-1]
        t_end = th[k + 1] if k + 1 < th.size else end_ns
        out["force_settle_s"] = (int(t_end) - start_ns) / 1e9
    fs = fh[th >= start_ns + settle_ns]
    if fs.size:
        dev = fs - fs.mean()
        out["force_mean_n"] = float(fs.mean())
        out["force_error_n"] = float(fs.mean() - force_n)
        out["force_osc_rms_n"] = float(np.sqrt(np.mean(dev * dev)))
        out["force_osc_peak_n"] = float(np.abs(dev).max())
    return out


def contact_hold_metrics(system: Any, sc: ContactHoldScenario) -> dict[str, Any]:
    """True force oscillation in the hold, tracking of the approach line, reaction latencies
    of the pause (true force crossing the SP's pause threshold -> the PC's pause) and the stop
    (true force crossing the stop threshold -> the relay opening)."""
    p = sc.params
    cfg = system.cfg
    out: dict[str, Any] = {"failures": failures(system), "rt_overruns": system.pc.overruns}
    t, f = system.probes.series("truth.force_n")
    hold = _phase_window(system, "hold")
    nan = float("nan")
    if hold is not None:
        # the fcomply verb's own window: from the hold mark to the verb's end
        t1 = min(hold[1], hold[0] + round(p.hold_s * 1e9))
        out.update(hold_force_metrics(t, f, hold[0], round(p.settle_s * 1e9), t1, p.force_n))
    # tracking: the true tip against the commanded straight segment above -> hover
    above, hover = sc.targets(cfg)
    app = _phase_window(system, "approach")
    if app is not None:
        cmds = [e.t_ns for e in system.events.events
                if e.kind == "command" and e.details.get("command") == "MoveLinear"
                and app[0] <= e.t_ns < app[1]]
        if cmds:
            nxt = [e.t_ns for e in system.events.events if e.kind == "command" and
                   e.t_ns > cmds[0]]
            end = nxt[0] if nxt else app[1]
            tt, x = system.probes.series("truth.tip_x_m")
            _, y = system.probes.series("truth.tip_y_m")
            _, z = system.probes.series("truth.tip_z_m")
            sel = (tt >= cmds[0]) & (tt < end)
            tip = np.column_stack([x[sel], y[sel], z[sel]])
            d = point_segment_distance(tip, np.asarray(above[:3]), np.asarray(hover[:3])) * 1e3
            out["track_max_mm"] = float(d.max()) if d.size else nan
            out["track_rms_mm"] = float(np.sqrt(np.mean(d * d))) if d.size else nan
    fw = cfg.sp.firmware
    ev = system.events.events
    for name, level, kind, source in (("pause", fw.pause_threshold_default_n, "pause", "PC"),
                                      ("stop", fw.stop_threshold_n, "relay_open", "relay")):
        win = _phase_window(system, name)
        lat = None
        if win is not None:
            tc = _crossing_ns(t, f, level, *win)
            if tc is not None:
                react = next((e.t_ns for e in ev if e.kind == kind and e.source == source
                              and e.t_ns >= tc), None)
                lat = (react - tc) / 1e6 if react is not None else None
        out[f"{name}_latency_ms"] = lat
    return out
