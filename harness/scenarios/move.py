"""`move`: boot, power on by the operator's button, joint and straight-line moves, power off.

The straight-line targets are this scenario's own numbers; the tracking metrics compare the
plant's true tool-tip path with the straight segments between them (an independent check of
the firmware's planner, kinematics and servo chain).
"""

from __future__ import annotations

import math
from collections.abc import Generator
from typing import Any

import numpy as np
import simpy

from firmware.commands import MoveJoint, MoveLinear, ServoOff, ServoOn
from harness.scenarios import register
from harness.scenarios.base import Operator, Scenario

# Tool-tip poses (x, y, z, yaw, pitch) in the base frame, clear of the femur block and post.
HOME_Q = (0.0, math.pi / 2, 0.45, 0.0, 0.0)
START_Q = (0.25, 1.45, 0.45, 0.0, 0.0)
LINES: tuple[tuple[float, float, float, float, float], ...] = (
    (0.40, 0.30, 0.22, 1.70, 0.0),
    (0.40, 0.10, 0.22, 1.70, 0.0),
    (0.30, 0.10, 0.26, 1.90, 0.15),
    (0.40, 0.30, 0.22, 1.70, 0.0),
)
LINE_SPEED_M_S = 0.05
SETTLE_S = 0.3


def point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance of each row of p from the segment a-b (metres)."""
    ab = b - a
    u = np.clip(((p - a) @ ab) / float(ab @ ab), 0.0, 1.0)
    return np.linalg.norm(p - (a + u[:, None] * ab), axis=1)


@register
class MoveScenario(Scenario):
    name = "move"
    summary = ("boot, operator power-on, joint and straight-line moves with the ball probe, "
               "power off; metrics: line tracking against the true tip")
    phases = ("boot", "power_on", "joint_move", "lines", "home", "power_off")
    duration_s = 20.9

    def script(self, op: Operator) -> Generator[simpy.Event, Any, None]:
        op.phase("boot")
        yield from op.wait_event("nmt_start", timeout_s=5.0)
        yield op.wait(0.2)
        op.phase("power_on")
        op.press_power_button()
        yield from op.wait_event("power_on", timeout_s=1.0)
        op.command(ServoOn())
        yield from op.wait_event("verb_done", timeout_s=5.0)
        op.phase("joint_move")
        op.command(MoveJoint(START_Q, speed_fraction=0.5))
        yield from op.wait_event("verb_done", timeout_s=30.0)
        op.command(MoveLinear(LINES[0], speed_m_s=LINE_SPEED_M_S))
        yield from op.wait_event("verb_done", timeout_s=30.0)
        op.phase("lines")
        for target in LINES[1:]:
            yield op.wait(SETTLE_S)
            op.command(MoveLinear(target, speed_m_s=LINE_SPEED_M_S))
            yield from op.wait_event("verb_done", timeout_s=30.0)
        yield op.wait(SETTLE_S)
        op.phase("home")
        op.command(MoveJoint(HOME_Q, speed_fraction=0.5))
        yield from op.wait_event("verb_done", timeout_s=30.0)
        op.command(ServoOff())
        yield from op.wait_event("verb_done", timeout_s=5.0)
        op.phase("power_off")
        op.press_stop_button()
        yield from op.wait_event("relay_open", timeout_s=1.0)
        yield op.wait(0.2)

    def metrics(self, system: Any) -> dict[str, Any]:
        return line_tracking(system, LINES)

    def overcut_mm(self, system: Any) -> float | None:
        # The planned path is the straight lines: the tip's worst distance from the one being
        # driven, from its command to the next command (or the end of a run that stopped).
        lines = line_tracking(system, LINES)["lines"]
        return max((ln["max_dev_mm"] for ln in lines), default=None)


def line_tracking(system: Any, lines: tuple[tuple[float, ...], ...]) -> dict[str, Any]:
    """Max and RMS distance (mm) of the true tip from each commanded straight segment, and its
    distance from the target when the next command is typed.

    Windows come from the operator's side only (the instants the MoveLinear commands were
    typed), never from the firmware's reports: line k is judged from its command to the next
    command (or the end of the run), against the segment from target k-1 to target k.
    """
    cmds = [e.t_ns for e in system.events.events
            if e.kind == "command" and e.details.get("command") == "MoveLinear"]
    nxt = [e.t_ns for e in system.events.events if e.kind == "command"]
    t, x = system.probes.series("truth.tip_x_m")
    _, y = system.probes.series("truth.tip_y_m")
    _, z = system.probes.series("truth.tip_z_m")
    tip = np.column_stack([x, y, z])
    out: dict[str, Any] = {"lines": []}
    worst, sq, n = 0.0, 0.0, 0
    final_errs = []
    for k, t0 in enumerate(cmds[: len(lines)]):
        t1 = next((c for c in nxt if c > t0), int(t[-1]) + 1)
        sel = (t >= t0) & (t < t1)
        b = np.asarray(lines[k][:3])
        # The first line starts wherever the joint move left the tip; the rest at a target.
        a = np.asarray(lines[k - 1][:3]) if k else tip[np.argmax(sel)]
        d = point_segment_distance(tip[sel], a, b) * 1e3
        end = float(np.linalg.norm(tip[sel][-1] - b) * 1e3)
        out["lines"].append({"target": list(lines[k]), "max_dev_mm": float(d.max()),
                             "rms_dev_mm": float(np.sqrt(np.mean(d * d))),
                             "end_error_mm": end})
        if k:  # segment between two commanded targets
            worst = max(worst, float(d.max()))
            sq += float(np.sum(d * d))
            n += d.size
        final_errs.append(end)
    out["line_max_dev_mm"] = worst
    out["line_rms_dev_mm"] = math.sqrt(sq / n) if n else float("nan")
    out["end_error_max_mm"] = max(final_errs) if final_errs else float("nan")
    out["lines_commanded"] = len(cmds)
    return out
