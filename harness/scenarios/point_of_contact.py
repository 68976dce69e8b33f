"""`point-of-contact`: paper 3.1 on the calibration post, its flat top from above and its
side horizontally (end-effector stiffness differs several times between the two).

Judged against the plant's geometry: the true surface point on each search line (the ball
centre line of the firmware's result, intersected with the post grown by the ball's radius).
"""

from __future__ import annotations

import math
from collections.abc import Generator
from dataclasses import dataclass
from typing import Any

import numpy as np
import simpy

from firmware.commands import IdentifyTool, PointOfContact
from harness.scenarios import register
from harness.scenarios.base import Operator, Scenario
from harness.scenarios.steps import StepFailed, failures, move_to, power_up, reports, run, shut_down


@dataclass(frozen=True)
class PocParams:
    """clearance_m: start of each search from the surface; side_depth_m: side search below
    the top; side_azimuth_deg: heading of the side search (None: from the robot's base
    towards the post); speed_m_s, threshold_n, readings: as the PointOfContact command."""

    clearance_m: float = 0.002
    side_depth_m: float = 0.008
    side_azimuth_deg: float | None = None
    speed_m_s: float = 0.002
    threshold_n: float = 3.0
    readings: int = 5
    identify: bool = True

    def __post_init__(self) -> None:
        if not 0.0 < self.clearance_m <= 0.02:
            raise ValueError(f"clearance_m: must be in (0, 0.02] m, got {self.clearance_m}")
        if not 0.0 < self.side_depth_m:
            raise ValueError("side_depth_m: must be > 0")
        if not 0.0 < self.speed_m_s <= 0.02:
            raise ValueError("speed_m_s: must be in (0, 0.02] m/s")
        if not 0.5 <= self.threshold_n <= 20.0:
            raise ValueError("threshold_n: must be in [0.5, 20] N")
        if self.readings < 3:
            raise ValueError("readings: must be >= 3")


def post_geometry(cfg: Any) -> tuple[np.ndarray, float, float]:
    """(axis xy, radius, top z) of the post from the plant configuration (ground truth)."""
    p = cfg.plant.post
    return (np.asarray(p.centre_xy_m, dtype=float), p.radius_m,
            cfg.plant.geometry.table_height_m + p.height_m)


def true_surface_point(cfg: Any, centre: np.ndarray, d: np.ndarray, ball_r: float
                       ) -> np.ndarray | None:
    """Where a ball moving along d through `centre` first touches the post (truth), plus the
    ball radius along d: the surface point the firmware's `point_m` estimates."""
    axis, radius, top = post_geometry(cfg)
    if abs(d[2]) > 0.99:  # vertical: the top face
        c = np.array([centre[0], centre[1], top + ball_r * (1.0 if d[2] < 0 else -1.0)])
        return c + ball_r * d
    # horizontal: first root of |c0_xy + s d_xy - axis| = radius + ball_r
    c0 = centre[:2] - axis
    dxy = d[:2] / np.linalg.norm(d[:2])
    b = float(c0 @ dxy)
    disc = b * b - (float(c0 @ c0) - (radius + ball_r) ** 2)
    if disc < 0.0:
        return None
    s = -b - math.sqrt(disc)
    c = np.array([*(axis + c0 + s * dxy), centre[2]])
    return c + ball_r * d


@register
class PointOfContactScenario(Scenario):
    name = "point-of-contact"
    summary = ("tactile point of contact (paper 3.1) on the post's top and side; metrics: "
               "contact points and their error against the true surface")
    Params = PocParams

    def searches(self, cfg: Any) -> list[tuple[np.ndarray, np.ndarray]]:
        """(start ball centre, direction) of the two searches."""
        p = self.params
        axis, radius, top = post_geometry(cfg)
        r = cfg.plant.tool("ball_probe").radius_m
        a = (math.atan2(axis[1], axis[0]) if p.side_azimuth_deg is None
             else math.radians(p.side_azimuth_deg))
        d_side = np.array([math.cos(a), math.sin(a), 0.0])
        top_start = np.array([axis[0], axis[1], top + r + p.clearance_m])
        side_start = np.array([*(axis - (radius + r + p.clearance_m) * d_side[:2]),
                               top - p.side_depth_m])
        return [(top_start, np.array([0.0, 0.0, -1.0])), (side_start, d_side)]

    def script(self, op: Operator) -> Generator[simpy.Event, Any, None]:
        p = self.params
        cfg = op.system.cfg
        try:
            yield from power_up(op)
            (top_start, d_top), (side_start, d_side) = self.searches(cfg)
            above = (*top_start[:2], top_start[2] + 0.03, 0.0, 0.0)
            yield from move_to(op, above)
            if p.identify:
                op.phase("identify_tool")
                yield from run(op, IdentifyTool(), 60.0)
            for start, d, name in ((top_start, d_top, "top"), (side_start, d_side, "side")):
                op.phase(f"search_{name}")
                hover = (*start[:2], top_start[2] + 0.01, 0.0, 0.0)
                yield from move_to(op, hover)
                yield from move_to(op, (*start, 0.0, 0.0), 0.02)
                yield from run(op, PointOfContact(tuple(d), speed_m_s=p.speed_m_s,
                                                  threshold_n=p.threshold_n,
                                                  readings=p.readings), 120.0)
                yield from move_to(op, hover, 0.02)
        except StepFailed:
            pass  # metrics list the failure; shut down as an operator would
        yield from shut_down(op)

    def metrics(self, system: Any) -> dict[str, Any]:
        return contact_metrics(system)


def contact_metrics(system: Any) -> dict[str, Any]:
    """Each point of contact the PC reported, with its error against the true surface."""
    cfg = system.cfg
    r = cfg.plant.tool("ball_probe").radius_m
    out: dict[str, Any] = {"contact_points_m": [], "contact_errors_mm": [],
                           "stiffness_n_per_m": [], "points": [], "failures": failures(system)}
    for rep in reports(system, "point_of_contact"):
        d = np.asarray(rep["direction"])
        truth = true_surface_point(cfg, np.asarray(rep["centre_m"]), d, r)
        err = (float(np.dot(np.asarray(rep["point_m"]) - truth, d)) * 1e3
               if truth is not None else float("nan"))
        out["contact_points_m"].append({"direction": rep["direction"],
                                        "point_m": rep["point_m"]})
        out["contact_errors_mm"].append(err)
        out["stiffness_n_per_m"].append(rep["stiffness_n_per_m"])
        out["points"].append(rep["points"])
    errs = [abs(e) for e in out["contact_errors_mm"]]
    out["contact_error_mm"] = max(errs) if errs else float("nan")
    return out
