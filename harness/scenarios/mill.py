"""`mill`: milling alone: boot, power on, cutter over the femur, mill a cavity, power off.

The cutter is mounted from the start (no tool change) and the registration is taken from the
true pose of the femur block: the CT frame is the bone block's frame (origin at its
lowest-x, -y, -z corner, axes along the base axes) and the PC is handed exactly that transform,
so the cavity errors measure milling alone.  The cavity is a box `mill.cavity_size_m`
(x, y, depth below the bone's top), centred on the block's top face, with edges rounded by the
burr radius; its top stands 1 mm above the bone.  `mill.fcv=false` mills the same path at the
constant feed a careful user would pick for the hardest bone.
"""

from __future__ import annotations

import math
from collections.abc import Generator
from dataclasses import replace
from typing import Any

import numpy as np
import simpy

from firmware.commands import MoveLinear, ServoOff, ServoOn
from firmware.cutpath import Cavity, CtPose, cut_path
from firmware.milling import MillCavity, MillSettings
from harness.milling_metrics import cavity_errors, path_progress, reversal_zone, windowed_rates
from harness.scenarios import register
from harness.scenarios.base import Operator, Scenario

YAW_RAD = math.pi / 2           # the arm's yaw at its initial pose: no re-orientation
CAVITY_ABOVE_BONE_M = 0.001     # the cavity's open top stands this far above the bone
APPROACH_SPEED_M_S = 0.1
RATE_WINDOW = 5                 # truth samples (250 Hz) per finite difference: about 20 ms


def plan(cfg: Any) -> tuple[Cavity, CtPose, MillSettings]:
    """The scenario's cavity (CT frame), the true CT -> base pose and the mill settings."""
    femur = cfg.plant.femur
    s: MillSettings = cfg.mill
    lo, hi = np.asarray(femur.bone_min_m), np.asarray(femur.bone_max_m)
    size = np.asarray(hi) - np.asarray(lo)
    sx, sy, depth = s.cavity_size_m
    if sx > size[0] or sy > size[1] or depth >= size[2]:
        raise ValueError(f"mill.cavity_size_m: {s.cavity_size_m} does not fit the bone block "
                         f"{tuple(float(v) for v in size)}")
    cx, cy, top = (float(v) for v in (0.5 * size[0], 0.5 * size[1], size[2]))
    cavity = Cavity((cx - 0.5 * sx, cy - 0.5 * sy, top - depth),
                    (cx + 0.5 * sx, cy + 0.5 * sy, top + CAVITY_ABOVE_BONE_M),
                    s.burr_radius_m)
    return cavity, CtPose(translation_m=femur.bone_min_m), s


def base_path(cfg: Any) -> np.ndarray:
    """The cut path's burr-centre waypoints in the base frame (n, 3)."""
    cavity, pose, s = plan(cfg)
    pts = cut_path(cavity, s.burr_radius_m, s.layer_depth_m, s.stepover_m, s.clearance_m)
    return np.array([pose.apply(p) for p in pts], dtype=float)


@register
class MillScenario(Scenario):
    name = "mill"
    summary = ("mill a cavity in the femur block (registration from the true pose), force-"
               "controlled velocity or constant feed (mill.fcv); metrics against the plan")

    def configure(self, cfg: Any) -> Any:
        return replace(cfg, plant=replace(cfg.plant, initial_tool="cutter"))

    def check(self, cfg: Any) -> None:
        base_path(cfg)  # the cavity fits the bone and the burr: ValueError naming the key

    def script(self, op: Operator) -> Generator[simpy.Event, Any, None]:
        cfg = op.system.cfg
        cavity, pose, settings = plan(cfg)
        start = tuple(float(v) for v in base_path(cfg)[0])
        op.phase("boot")
        yield from op.wait_event("nmt_start", timeout_s=5.0)
        yield op.wait(0.2)
        op.phase("power_on")
        op.press_power_button()
        yield from op.wait_event("power_on", timeout_s=1.0)
        op.command(ServoOn())
        yield from op.wait_event("verb_done", timeout_s=5.0)
        op.phase("approach")
        op.command(MoveLinear((*start, YAW_RAD, 0.0), speed_m_s=APPROACH_SPEED_M_S))
        yield from op.wait_event("verb_done", timeout_s=30.0)
        yield op.wait(0.3)  # the tool settles: the mill verb tares the force here
        op.phase("mill")
        op.command(MillCavity(cavity, pose, settings, YAW_RAD))
        yield from op.wait_event("verb_done", timeout_s=1800.0)
        op.phase("retract")
        op.command(MoveLinear((start[0], start[1], start[2] + 0.03, YAW_RAD, 0.0),
                              speed_m_s=APPROACH_SPEED_M_S))
        yield from op.wait_event("verb_done", timeout_s=30.0)
        op.command(ServoOff())
        yield from op.wait_event("verb_done", timeout_s=5.0)
        op.phase("power_off")
        op.press_stop_button()
        yield from op.wait_event("relay_open", timeout_s=1.0)
        yield op.wait(0.2)

    def metrics(self, system: Any) -> dict[str, Any]:
        return mill_metrics(system)


def mill_metrics(system: Any) -> dict[str, Any]:
    """Cavity errors, milling time, forces and path kinematics from the plant's truth."""
    cfg = system.cfg
    cavity, pose, s = plan(cfg)
    femur = cfg.plant.femur
    lo, hi = np.asarray(femur.bone_min_m), np.asarray(femur.bone_max_m)
    err = cavity_errors(np.asarray(system.plant.bone_swept()), cavity, pose, lo, hi)
    t_ns, x = system.probes.series("truth.tip_x_m")
    _, y = system.probes.series("truth.tip_y_m")
    _, z = system.probes.series("truth.tip_z_m")
    _, force = system.probes.series("truth.force_n")
    t = np.asarray(t_ns, dtype=float) * 1e-9
    tip = np.column_stack([x, y, z])
    r = s.burr_radius_m
    # Milling window: the burr sphere touches the bone block's box.
    gap = np.linalg.norm(np.maximum(np.maximum(lo - tip, tip - hi), 0.0), axis=1)
    in_bone = np.flatnonzero(gap < r)
    out: dict[str, Any] = {
        "overcut_mm": err.overcut_mm, "undercut_mm": err.undercut_mm,
        "cavity_rms_mm": err.cavity_rms_mm, "removal_spheres": err.removal_spheres,
        "fcv": s.fcv, "max_force_n": s.max_force_n,
    }
    if in_bone.size < 2 * RATE_WINDOW + 2:
        out.update(mill_time_s=0.0, peak_force_n=float(np.max(force, initial=0.0)))
        return out
    i0, i1 = int(in_bone[0]), int(in_bone[-1]) + 1
    sel = slice(i0, i1)
    path = base_path(cfg)
    prog = path_progress(tip[sel], path)
    _, v_path = windowed_rates(t[sel], prog, RATE_WINDOW)
    # Where the path turns back on itself (layer ramps) progress is ambiguous: leave it out.
    zone = reversal_zone(tip[sel], path)
    v_path = v_path[~(zone[RATE_WINDOW:] | zone[:-RATE_WINDOW])]
    tv, v = windowed_rates(t[sel], tip[sel], RATE_WINDOW)
    _, acc = windowed_rates(tv, v, RATE_WINDOW)
    out.update(
        mill_time_s=float(t[i1 - 1] - t[i0]),
        peak_force_n=float(np.max(force[sel])),
        mean_force_n=float(np.mean(force[sel])),
        min_path_velocity_mm_s=float(v_path.min() * 1e3),
        mean_path_velocity_mm_s=float((prog[-1] - prog[0]) / (t[i1 - 1] - t[i0]) * 1e3),
        max_accel_mm_s2=float(np.linalg.norm(acc, axis=1).max() * 1e3),
        removed_volume_mm3=float(system.truth().removed_volume_m3 * 1e9),
    )
    return out
