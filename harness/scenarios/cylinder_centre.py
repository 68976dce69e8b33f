"""`cylinder-centre`: the post's top centre by paper 3.2 (three top, three edge contacts),
judged against the post's true top centre."""

from __future__ import annotations

from collections.abc import Generator
from dataclasses import dataclass
from typing import Any

import numpy as np
import simpy

from firmware.commands import CylinderCentre, IdentifyTool
from harness.scenarios import register
from harness.scenarios.base import Operator, Scenario
from harness.scenarios.point_of_contact import post_geometry
from harness.scenarios.steps import StepFailed, failures, move_to, power_up, reports, run, shut_down


@dataclass(frozen=True)
class CentreParams:
    """yaw_rad, pitch_rad: tool orientation during the search; guess_error_m: how far
    (x, y, z) the operator's guess of the top centre is from the true one; clearance_m,
    depth_m: as the CylinderCentre command."""

    yaw_rad: float = 0.0
    pitch_rad: float = 0.0
    guess_error_m: tuple[float, float, float] = (0.001, -0.0005, 0.0)
    clearance_m: float = 0.003
    depth_m: float = 0.004

    def __post_init__(self) -> None:
        if not -1.2 <= self.pitch_rad <= 1.2:
            raise ValueError("pitch_rad: must be in [-1.2, 1.2]")
        if max(abs(v) for v in self.guess_error_m) > 0.003:
            raise ValueError("guess_error_m: each component within +-3 mm (the search "
                             "starts from the guess)")
        if not 0.0 < self.clearance_m <= 0.01 or not 0.0 < self.depth_m <= 0.02:
            raise ValueError("clearance_m in (0, 10 mm], depth_m in (0, 20 mm]")


def centre_guess(cfg: Any, error_m: tuple[float, ...]) -> np.ndarray:
    """Ball centre touching the post's top centre (truth) plus the operator's error."""
    axis, _, top = post_geometry(cfg)
    r = cfg.plant.tool("ball_probe").radius_m
    return np.array([axis[0], axis[1], top + r]) + np.asarray(error_m, dtype=float)


def find_centre(op: Operator, guess: np.ndarray, yaw: float, pitch: float, radius: float,
                clearance: float, depth: float) -> Generator[simpy.Event, Any, None]:
    """Hover above the guess at the orientation, then the CylinderCentre verb."""
    yield from move_to(op, (guess[0], guess[1], guess[2] + 0.02, yaw, pitch), 0.1)
    yield from run(op, CylinderCentre(tuple(float(v) for v in guess), radius, yaw, pitch,
                                      depth_m=depth, clearance_m=clearance), 300.0)


@register
class CylinderCentreScenario(Scenario):
    name = "cylinder-centre"
    summary = ("top centre of the calibration post by three top and three edge contacts "
               "(paper 3.2); metrics: centre and its error against the true top centre")
    Params = CentreParams

    def script(self, op: Operator) -> Generator[simpy.Event, Any, None]:
        p = self.params
        cfg = op.system.cfg
        guess = centre_guess(cfg, p.guess_error_m)
        try:
            yield from power_up(op)
            yield from move_to(op, (guess[0], guess[1], guess[2] + 0.03, p.yaw_rad,
                                    p.pitch_rad), 0.1)
            op.phase("identify_tool")
            yield from run(op, IdentifyTool(), 60.0)
            op.phase("cylinder_centre")
            yield from find_centre(op, guess, p.yaw_rad, p.pitch_rad, cfg.plant.post.radius_m,
                                   p.clearance_m, p.depth_m)
        except StepFailed:
            pass
        yield from shut_down(op)

    def metrics(self, system: Any) -> dict[str, Any]:
        cfg = system.cfg
        axis, _, top = post_geometry(cfg)
        r = cfg.plant.tool("ball_probe").radius_m
        out: dict[str, Any] = {"failures": failures(system)}
        found = reports(system, "cylinder_centre")
        if found:
            c = np.asarray(found[-1]["centre_m"]) - r * np.asarray(found[-1]["normal"])
            truth = np.array([axis[0], axis[1], top])
            out["cylinder_centre_m"] = [float(v) for v in c]
            out["contact_error_mm"] = float(np.linalg.norm(c - truth) * 1e3)
            out["radius_error_mm"] = (found[-1]["radius_m"] - cfg.plant.post.radius_m - r) * 1e3
        return out
