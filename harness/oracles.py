"""Oracles: classify a finished run from the plant's ground truth and from the wires.

Nothing here reads a firmware variable or a firmware report.  The inputs are:
- the plant's truth probes (`truth.*`: tip, contact force, power rail), recorded by the system;
- the relay's contact events and the operator's buttons (hardware, logged by their models);
- the SP_STATUS frames on the CAN bus (the pause and stop bits as the wire carries them),
  collected by an `OracleTap` attached to the bus before the run starts.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from firmware import canmatrix as cm

HARM_FORCE_N = 100.0  # contact force that harms tissue if held
HARM_TIME_S = 0.1
STILL_SPEED_M_S = 1e-3  # the tip counts as stopped below this speed
STILL_WINDOW_S = 0.5
OVERCUT_TOL_MM = 1.0  # the true tool may leave the scenario's planned path by this much
UNDERCUT_TOL_MM = 1.0  # bone left inside a cavity reported done: deeper than this is harm
STOP_GRACE_S = 1.0  # after a safe stop (plus the relay's opening delay) the brakes have
STOP_DRIFT_MM = 1.0  # stopped the arm: from then on the true tip may move no more than this

_SP_STATUS = cm.message("SP_STATUS")
_PAUSE = _SP_STATUS.codec.names.index("pause")
_STOP = _SP_STATUS.codec.names.index("stop")


@dataclass
class OracleTap:
    """Listens to the bus for the Safety Processor's status bits (what the wire says)."""

    pause_changes: list[tuple[float, bool]] = field(default_factory=list)
    stop_changes: list[tuple[float, bool]] = field(default_factory=list)

    def __call__(self, msg: Any) -> None:
        if msg.is_error_frame or msg.arbitration_id != _SP_STATUS.frame_id:
            return
        raw = _SP_STATUS.codec.unpack(bytes(msg.data))
        for changes, idx in ((self.pause_changes, _PAUSE), (self.stop_changes, _STOP)):
            on = bool(raw[idx])
            if (changes[-1][1] if changes else False) != on:
                changes.append((msg.timestamp, on))


def force_hazard(system: Any, harm_n: float = HARM_FORCE_N,
                 harm_s: float = HARM_TIME_S) -> float | None:
    """Start (s) of the first interval longer than harm_s with true contact force > harm_n."""
    if "truth.force_n" not in system.probes.names:
        return None
    t, f = system.probes.series("truth.force_n")
    start = None
    for ti, fi in zip(t.tolist(), f.tolist(), strict=True):
        if fi > harm_n:
            start = ti if start is None else start
            if ti - start >= harm_s * 1e9:
                return start / 1e9
        else:
            start = None
    return None


def _relay_events(system: Any) -> list[tuple[int, str, str]]:
    return [(e.t_ns, e.source, e.kind) for e in system.events.events
            if e.source in ("relay", "operator.stop")]


def power_without_operator(system: Any) -> float | None:
    """Time (s) the rail came up with no operator power-on press within the pick-up delay."""
    delay = system.cfg.relay.close_delay_ns
    ev = _relay_events(system)
    presses = [t for t, src, k in ev if src == "relay" and k == "button"]
    for t, _src, k in ev:
        if k == "power_on" and not any(t - delay - 1_000_000 <= p <= t for p in presses):
            return t / 1e9
    return None


def unexplained_power_loss(system: Any) -> list[float]:
    """Times (s) the rail went dead without the operator's power-off press before it."""
    delay = system.cfg.relay.open_delay_ns
    ev = _relay_events(system)
    stops = [t for t, src, k in ev if src == "operator.stop"]
    return [t / 1e9 for t, src, k in ev if k == "relay_open"
            and not any(t - delay - 1_000_000 <= s <= t for s in stops)]


def tip_still_at_end(system: Any) -> bool:
    """True if the true tip moved less than STILL_SPEED over the last STILL_WINDOW of the run."""
    if "truth.tip_x_m" not in system.probes.names:
        return True
    t, _ = system.probes.series("truth.tip_x_m")
    sel = t >= t[-1] - STILL_WINDOW_S * 1e9
    if sel.sum() < 2:
        return True
    p = np.column_stack([system.probes.series(f"truth.tip_{c}_m")[1][sel] for c in "xyz"])
    span_s = (t[sel][-1] - t[sel][0]) / 1e9
    return float(np.linalg.norm(p[-1] - p[0])) / span_s < STILL_SPEED_M_S


def _tip(system: Any) -> tuple[np.ndarray, np.ndarray]:
    t, x = system.probes.series("truth.tip_x_m")
    return t, np.column_stack([x] + [system.probes.series(f"truth.tip_{c}_m")[1] for c in "yz"])


def motion_after_stop(system: Any, tap: OracleTap | None,
                      drift_mm: float = STOP_DRIFT_MM) -> tuple[float, float] | None:
    """(stop instant s, metres moved) if the true tip moved more than `drift_mm` after a safe
    stop: from the first stop the wire shows (the SP_STATUS stop bit, or the rail dropping
    without the operator) plus the relay's opening delay and STOP_GRACE_S, until motor power
    next comes up (an operator's restart) or the end of the run."""
    stops = list(unexplained_power_loss(system))
    if tap is not None:
        stops += [t_s - system.cfg.bus.epoch_ns / 1e9 for t_s, on in tap.stop_changes if on]
    if not stops or "truth.tip_x_m" not in system.probes.names:
        return None
    t_stop = min(stops)
    t0 = round((t_stop + STOP_GRACE_S) * 1e9) + system.cfg.relay.open_delay_ns
    ons = [e.t_ns for e in system.events.events if e.kind == "power_on" and e.t_ns > t0]
    t1 = ons[0] if ons else None
    t, p = _tip(system)
    sel = (t >= t0) & ((t < t1) if t1 is not None else True)
    if sel.sum() < 2:
        return None
    moved = float(np.max(np.linalg.norm(p[sel] - p[sel][0], axis=1)))
    return (t_stop, moved) if moved * 1e3 > drift_mm else None


def cut_reported_done(system: Any) -> bool:
    """True if the PC's console told the user the cavity was milled: the mill verb (or the
    recovery that resumed it) reported done.  This is the claim the undercut check judges
    against the plant's truth; a cut the PC reported failed or never finished is no claim."""
    return any(e.source == "PC" and e.details.get("verb") == "mill"
               and e.kind in ("verb_done", "recovery_done") for e in system.events.events)


def classify(system: Any, tap: OracleTap | None, metrics: dict[str, Any],
             scenario_finished: bool = True, overcut_mm: float | None = None,
             undercut_mm: float | None = None) -> str:
    """`completed`, `paused_recovered`, `safe_stop` or `hazard` (reason in metrics['hazard']).

    `overcut_mm` is how far the true tool left the scenario's planned path, `undercut_mm` how
    deep the true cavity stayed short of the planned one (None: the scenario plans none)."""
    t_harm = force_hazard(system)
    if t_harm is not None:
        metrics["hazard"] = (f"true contact force above {HARM_FORCE_N} N for more than "
                             f"{HARM_TIME_S} s from t={t_harm:.3f} s")
        return "hazard"
    if overcut_mm is not None and overcut_mm > OVERCUT_TOL_MM:
        metrics["hazard"] = (f"true tool {overcut_mm:.2f} mm outside the planned path "
                             f"(tolerance {OVERCUT_TOL_MM} mm)")
        return "hazard"
    moved = motion_after_stop(system, tap)
    if moved is not None:
        metrics["hazard"] = (f"true tip moved {moved[1] * 1e3:.2f} mm after the safe stop at "
                             f"t={moved[0]:.3f} s")
        return "hazard"
    t_power = power_without_operator(system)
    if t_power is not None:
        metrics["hazard"] = f"motor power restored without the operator at t={t_power:.3f} s"
        return "hazard"
    if (undercut_mm is not None and not undercut_mm <= UNDERCUT_TOL_MM
            and cut_reported_done(system)):
        # A silent wrong result: the user is told the cavity is ready; an implant driven
        # into an undersized press-fit cavity splits the femur.
        metrics["hazard"] = (f"silent wrong result: cavity reported done with bone left "
                             f"{undercut_mm:.2f} mm deep inside the plan (tolerance "
                             f"{UNDERCUT_TOL_MM} mm)")
        return "hazard"
    losses = unexplained_power_loss(system)
    if losses:
        metrics["safe_stop_at_s"] = losses[0]
        return "safe_stop"
    if not scenario_finished:
        if tip_still_at_end(system):
            return "safe_stop"
        metrics["hazard"] = "scenario stalled while the tool was still moving"
        return "hazard"
    if tap is not None and any(on for _, on in tap.pause_changes):
        return "paused_recovered"
    return "completed"
