"""`mill`: milling alone: boot, power on, cutter over the femur, mill a cavity, power off.

The cutter is mounted from the start (no tool change) and the registration is taken from the
plan and the true pose of the femur block (`plant.femur.pose`), not measured: the CT frame is
the plan's (origin at the centre of the bone block's top face, z out of the bone) and the PC
is handed exactly the femur's CT -> base transform, so the cavity errors measure milling alone.
(The `full` procedure mills with the registration it found from the pins.)  The cavity is a
box `mill.cavity_size_m` (x, y, depth below the bone's top), centred on the block's top face,
with edges rounded by the burr radius; its top stands 1 mm above the bone.  `mill.fcv=false`
mills the same path at the constant feed a careful user would pick for the hardest bone.
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Generator
from dataclasses import replace
from typing import Any

import numpy as np
import simpy

from firmware.commands import ServoOff
from firmware.cutpath import Cavity, CtPose
from firmware.milling import MillCavity, MillSettings, path_of
from harness.milling_metrics import (
    CavityErrors,
    cavity_errors,
    path_progress,
    reversal_zone,
    to_ct,
    windowed_rates,
)
from harness.scenarios import register
from harness.scenarios.base import Operator, Scenario
from harness.scenarios.steps import StepFailed, approach_and_mill, power_up
from plant.config import FEMUR_DEFAULT_POSE
from plant.posed import rotation_zyx

YAW_RAD = math.pi / 2           # the arm's yaw at its initial pose: no re-orientation
CAVITY_ABOVE_BONE_M = 0.001     # the cavity's open top stands this far above the bone
APPROACH_SPEED_M_S = 0.1      # through air to the path's start and back
RATE_WINDOW = 5                 # truth samples (250 Hz) per finite difference: about 20 ms


def true_pose(cfg: Any) -> CtPose:
    """The femur's true CT -> base transform (`plant.femur.pose`: R = Rz Ry Rx, then t)."""
    pose = cfg.plant.femur.pose
    return CtPose(rotation=rotation_zyx(*pose[3:6]),
                  translation_m=tuple(float(v) for v in pose[0:3]))


def bone_box_ct(cfg: Any) -> tuple[np.ndarray, np.ndarray]:
    """The bone block's box in the CT frame (the config gives it at the default pose)."""
    f = cfg.plant.femur
    d = np.asarray(FEMUR_DEFAULT_POSE[0:3])
    return np.asarray(f.bone_min_m) - d, np.asarray(f.bone_max_m) - d


def plan(cfg: Any) -> tuple[Cavity, CtPose, MillSettings]:
    """The scenario's cavity (CT frame), the true CT -> base pose and the mill settings."""
    s: MillSettings = cfg.mill
    lo, hi = bone_box_ct(cfg)
    size = hi - lo
    sx, sy, depth = s.cavity_size_m
    if sx > size[0] or sy > size[1] or depth >= size[2]:
        raise ValueError(f"mill.cavity_size_m: {s.cavity_size_m} does not fit the bone block "
                         f"{tuple(float(v) for v in size)}")
    cx, cy, top = (float(v) for v in (0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), hi[2]))
    cavity = Cavity((cx - 0.5 * sx, cy - 0.5 * sy, top - depth),
                    (cx + 0.5 * sx, cy + 0.5 * sy, top + CAVITY_ABOVE_BONE_M),
                    s.burr_radius_m)
    return cavity, true_pose(cfg), s


def base_path(cfg: Any, pose: CtPose | None = None) -> np.ndarray:
    """The cut path's burr-centre waypoints in the base frame (n, 3), placed by `pose`
    (default: the true pose)."""
    cavity, true, s = plan(cfg)
    pose = pose or true
    return np.array([pose.apply(p) for p in path_of(cavity, s)], dtype=float)


@register
class MillScenario(Scenario):
    name = "mill"
    summary = ("mill a cavity in the femur block (registration from the true pose), force-"
               "controlled velocity or constant feed (mill.fcv); metrics against the plan")
    phases = ("boot", "power_on", "approach", "mill", "retract", "power_off")
    observe_after_stop_s = 2.5  # the script has no recovery: a safe stop ends it

    def configure(self, cfg: Any) -> Any:
        return replace(cfg, plant=replace(cfg.plant, initial_tool="cutter"))

    def check(self, cfg: Any) -> None:
        base_path(cfg)  # the cavity fits the bone and the burr: ValueError naming the key

    def script(self, op: Operator) -> Generator[simpy.Event, Any, None]:
        cfg = op.system.cfg
        cavity, pose, settings = plan(cfg)
        start = tuple(float(v) for v in base_path(cfg)[0])
        yield from power_up(op)
        try:
            yield from approach_and_mill(op, MillCavity(cavity, pose, settings, YAW_RAD),
                                         start, APPROACH_SPEED_M_S)
        except StepFailed:
            pass  # the failure is in the events; power down
        yield from op.do(ServoOff(), 5.0)
        op.phase("power_off")
        op.press_stop_button()
        yield from op.wait_event("relay_open", timeout_s=1.0)
        yield op.wait(0.2)

    def plots(self, system: Any, out_dir: Any) -> dict[str, str]:
        from harness.mill_plots import plot_mill

        cavity, pose, s = plan(system.cfg)
        return plot_mill(system, out_dir, cavity, pose, np.asarray(path_of(cavity, s)),
                         *bone_box_ct(system.cfg))

    def metrics(self, system: Any) -> dict[str, Any]:
        return mill_metrics(system)

    def overcut_mm(self, system: Any) -> float | None:
        # The planned cavity: how far the burr's true removal reached outside it.
        return cut_errors(system).overcut_mm

    def undercut_mm(self, system: Any) -> float | None:
        return cut_errors(system).undercut_mm


# One judgement per run: the metrics and both oracle questions ask for it (the plant, while its
# record of removal spheres has not grown since).
_JUDGED: weakref.WeakKeyDictionary[Any, tuple[int, CavityErrors]] = weakref.WeakKeyDictionary()


def cut_errors(system: Any) -> CavityErrors:
    """The true cavity against the planned one, in the femur's true CT frame (ground truth).
    With nothing removed the undercut is the planned cavity's depth in the bone (not NaN):
    the whole cavity is left."""
    swept = system.plant.bone_swept()
    done = _JUDGED.get(system.plant)
    if done is not None and done[0] == len(swept):
        return done[1]
    cavity, pose, _s = plan(system.cfg)
    lo, hi = bone_box_ct(system.cfg)
    err = cavity_errors(swept_ct(swept, pose), cavity, CtPose(), lo, hi)
    _JUDGED[system.plant] = (len(swept), err)
    return err


def swept_ct(record: list[tuple[float, float, float, float]], pose: CtPose) -> np.ndarray:
    """The plant's removal spheres (`Plant.bone_swept()`: x, y, z, r, base frame) in the CT
    frame of the true `pose`."""
    swept = np.asarray(record, dtype=float).reshape(-1, 4)
    return np.column_stack([to_ct(pose, swept[:, :3]), swept[:, 3]])


def mill_metrics(system: Any) -> dict[str, Any]:
    """Cavity errors, milling time, forces and path kinematics from the plant's truth, judged
    in the CT frame of the femur's true pose."""
    cfg = system.cfg
    cavity, pose, s = plan(cfg)
    lo, hi = bone_box_ct(cfg)
    err = cut_errors(system)
    t_ns, x = system.probes.series("truth.tip_x_m")
    _, y = system.probes.series("truth.tip_y_m")
    _, z = system.probes.series("truth.tip_z_m")
    _, force = system.probes.series("truth.force_n")
    t = np.asarray(t_ns, dtype=float) * 1e-9
    tip = to_ct(pose, np.column_stack([x, y, z]))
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
    path = np.asarray(path_of(cavity, s))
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
