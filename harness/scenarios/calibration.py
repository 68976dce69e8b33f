"""`calibration`: end-effector calibration (paper 3) on the post.

The PC finds the post's top centre (paper 3.2) at several tool orientations with its nominal
tool offset, fits the offset (pivot model, `firmware.calibration`) and uses it from then on.
Judged against the plant's true offset: the tool's `offset_m` plus `plant.errors.tool_offset_m`.
"""

from __future__ import annotations

from collections.abc import Generator
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import simpy

from firmware.commands import CalibrateTool, IdentifyTool
from harness.scenarios import register
from harness.scenarios.base import Operator, Scenario
from harness.scenarios.cylinder_centre import centre_guess, find_centre
from harness.scenarios.steps import StepFailed, failures, move_to, power_up, reports, run, shut_down


@dataclass(frozen=True)
class CalibrationParams:
    """orientations: (yaw, pitch) pairs in rad, flattened (yaw0, pitch0, yaw1, ...), at
    least three with two distinct pitches; clearance_m: each search's start from the post
    (larger than the tool offset error); depth_m: edge searches below the top."""

    orientations: tuple[float, ...] = field(default=(0.0, 0.0, 2.0, 0.0, 0.0, 0.35, -2.0, 0.35),
                                            metadata={"variable_length": True})
    clearance_m: float = 0.004
    depth_m: float = 0.004

    def __post_init__(self) -> None:
        o = self.orientations
        if len(o) % 2 or len(o) < 6:
            raise ValueError("orientations: (yaw, pitch) pairs, at least three")
        if len({round(p, 6) for p in o[1::2]}) < 2:
            raise ValueError("orientations: need two distinct pitches (else the offset "
                             "along the tool axis is not observable)")
        if any(abs(p) > 1.0 for p in o[1::2]):
            raise ValueError("orientations: pitches within +-1.0 rad")
        if not 0.0 < self.clearance_m <= 0.01:
            raise ValueError("clearance_m: in (0, 10 mm]")

    def pairs(self) -> list[tuple[float, float]]:
        return list(zip(self.orientations[0::2], self.orientations[1::2], strict=True))


@register
class CalibrationScenario(Scenario):
    name = "calibration"
    summary = ("end-effector calibration: the post's top centre from several orientations, "
               "tool offset fitted; metrics: tool_offset_m and its error against the truth")
    Params = CalibrationParams

    def script(self, op: Operator) -> Generator[simpy.Event, Any, None]:
        p = self.params
        cfg = op.system.cfg
        guess = centre_guess(cfg, (0.0, 0.0, 0.0))
        radius = cfg.plant.post.radius_m
        try:
            yield from power_up(op)
            yield from move_to(op, (guess[0], guess[1], guess[2] + 0.03, 0.0, 0.0), 0.1)
            op.phase("identify_tool")
            yield from run(op, IdentifyTool(), 60.0)
            for k, (yaw, pitch) in enumerate(p.pairs()):
                op.phase(f"orientation_{k}")
                yield from find_centre(op, guess, yaw, pitch, radius, p.clearance_m, p.depth_m)
            op.phase("fit")
            yield from run(op, CalibrateTool(count=len(p.pairs())), 5.0)
        except StepFailed:
            pass
        yield from shut_down(op)

    def metrics(self, system: Any) -> dict[str, Any]:
        cfg = system.cfg
        tool = cfg.plant.tool("ball_probe")
        truth = np.asarray(tool.offset_m) + np.asarray(cfg.plant.errors.tool_offset_m)
        out: dict[str, Any] = {"failures": failures(system),
                               "true_tool_offset_m": [float(v) for v in truth],
                               "centres_found": len(reports(system, "cylinder_centre"))}
        cal = reports(system, "tool_calibrated")
        if cal:
            t = np.asarray(cal[-1]["tool_offset_m"])
            out["tool_offset_m"] = [float(v) for v in t]
            out["tool_offset_error_mm"] = float(np.linalg.norm(t - truth) * 1e3)
            out["fit_residual_mm"] = cal[-1]["residual_m"] * 1e3
        return out
