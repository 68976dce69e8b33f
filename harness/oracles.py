"""Oracles: classify a finished run from the plant's ground truth and the wires' events.

The firmware's own beliefs are never used: the hazard checks read the truth probes that the
system records from the plant, and the safe-stop check reads the relay's contact events.
"""

from __future__ import annotations

from typing import Any

HARM_FORCE_N = 100.0  # contact force that harms tissue if held
HARM_TIME_S = 0.1


def force_hazard(system: Any, harm_n: float = HARM_FORCE_N,
                 harm_s: float = HARM_TIME_S) -> float | None:
    """Time of the first interval longer than harm_s with true contact force above harm_n."""
    if "truth.force_n" not in system.probes.names:
        return None
    t, f = system.probes.series("truth.force_n")
    above = f > harm_n
    if not above.any():
        return None
    start = None
    for ti, a in zip(t, above, strict=False):
        if a and start is None:
            start = ti
        elif not a:
            start = None
        if start is not None and ti - start >= harm_s * 1e9:
            return float(start) / 1e9
    return None


def classify(system: Any, metrics: dict[str, Any]) -> str:
    """`completed`, `paused_recovered`, `safe_stop` or `hazard` (with metrics['hazard'])."""
    t_harm = force_hazard(system)
    if t_harm is not None:
        metrics["hazard"] = f"true contact force above {HARM_FORCE_N} N for more than " \
                            f"{HARM_TIME_S} s from t={t_harm:.3f} s"
        return "hazard"
    kinds = [e.kind for e in system.events.events]
    operator_off = any(e.kind == "button" and e.source == "operator.stop"
                       for e in system.events.events)
    if ("relay_open" in kinds and not operator_off) or "emcy" in kinds or "fault" in kinds:
        return "safe_stop"
    if "pause" in kinds:
        return "paused_recovered"
    return "completed"


