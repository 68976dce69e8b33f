"""Milling figures of a run (`run --plot` of `mill` and `full`): force and feed rate along the
cut path, and the map of the cut cavity's deviation from the plan (plant ground truth)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # files only, never a window
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from firmware.cutpath import CtPose  # noqa: E402
from harness.milling_metrics import (  # noqa: E402
    SURFACE_BAND_M,
    deviation_samples,
    path_progress,
    reversal_zone,
    to_ct,
)


def plot_mill(system: Any, out_dir: Path, cavity: Any, pose: Any, path_ct: np.ndarray,
              bone_lo_ct: np.ndarray, bone_hi_ct: np.ndarray,
              rate_window: int = 5) -> dict[str, str]:
    """Write mill_path.png and cavity_deviation.png; returns {figure: file name}.  Everything
    is drawn in the CT frame of the femur's true `pose` (CT -> base): the cut `path_ct`, the
    bone block's box, the true tip and the plant's removal spheres moved into it."""
    cfg = system.cfg
    lo, hi = np.asarray(bone_lo_ct), np.asarray(bone_hi_ct)
    path = np.asarray(path_ct)
    t_ns, x = system.probes.series("truth.tip_x_m")
    _, y = system.probes.series("truth.tip_y_m")
    _, z = system.probes.series("truth.tip_z_m")
    _, force = system.probes.series("truth.force_n")
    t = np.asarray(t_ns, float) * 1e-9
    tip = to_ct(pose, np.column_stack([x, y, z]))
    r = cfg.mill.burr_radius_m
    gap = np.linalg.norm(np.maximum(np.maximum(lo - tip, tip - hi), 0.0), axis=1)
    in_bone = np.flatnonzero(gap < r)
    files: dict[str, str] = {}
    if in_bone.size > 2 * rate_window:
        sel = slice(int(in_bone[0]), int(in_bone[-1]) + 1)
        s = path_progress(tip[sel], path)
        w = rate_window
        feed = (s[w:] - s[:-w]) / (t[sel][w:] - t[sel][:-w])
        # Where the path turns back on itself progress is ambiguous (as in the metrics): gaps.
        zone = reversal_zone(tip[sel], path)
        feed[zone[w:] | zone[:-w]] = np.nan
        fig, (a1, a2) = plt.subplots(2, 1, figsize=(10, 5.5), sharex=True)
        a1.plot(s * 1e3, force[sel], lw=0.6, label="true cutting force |F| (plant)")
        a1.axhline(cfg.mill.max_force_n, color="r", ls="--", lw=0.8, label="MaxForce")
        a1.set(ylabel="|F| [N]", title="force along the cut path")
        a1.legend(loc="upper right", fontsize=8)
        a2.plot(0.5 * (s[w:] + s[:-w]) * 1e3, feed * 1e3, lw=0.6)
        a2.set(xlabel="arc length along the cut path [mm]", ylabel="feed rate [mm/s]",
               title="true feed rate along the path (20 ms differences; gaps: turn-backs)")
        fig.tight_layout()
        fig.savefig(out_dir / "mill_path.png", dpi=110)
        plt.close(fig)
        files["mill_path"] = "mill_path.png"
    swept = np.asarray(system.plant.bone_swept(), float).reshape(-1, 4)
    if len(swept):
        swept = np.column_stack([to_ct(pose, swept[:, :3]), swept[:, 3]])
        files.update(_deviation_map(swept, cavity, CtPose(), lo, hi, out_dir))
    return files


def _deviation_map(swept: np.ndarray, cavity: Any, pose: Any, lo: np.ndarray, hi: np.ndarray,
                   out_dir: Path) -> dict[str, str]:
    pts, s, d = deviation_samples(swept, cavity, pose, lo, hi)
    on = np.abs(s) <= SURFACE_BAND_M
    pts, dev = pts[on], (d[on] - s[on]) * 1e3  # mm, positive: bone left (undercut)
    rot = np.asarray(pose.rotation, float)
    p = (pts - np.asarray(pose.translation_m)) @ rot  # CT frame
    c_lo, c_hi = np.asarray(cavity.lo_m), np.asarray(cavity.hi_m)
    rc = cavity.corner_radius_m
    floor = p[:, 2] < c_lo[2] + rc
    # Walls unrolled: arc length around the box's inner rectangle (sides in turn y-, x+, y+, x-).
    ilo, ihi = c_lo[:2] + rc, c_hi[:2] - rc
    wx, wy = ihi - ilo
    q = np.clip(p[:, :2], ilo, ihi)
    u = np.where(p[:, 1] < ilo[1], q[:, 0] - ilo[0],
        np.where(p[:, 0] > ihi[0], wx + q[:, 1] - ilo[1],
        np.where(p[:, 1] > ihi[1], wx + wy + ihi[0] - q[:, 0],
                 2 * wx + wy + ihi[1] - q[:, 1])))
    lim = max(0.1, float(np.abs(dev).max()))
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 4.8), width_ratios=(1, 2))
    kw = dict(c=None, cmap="coolwarm", vmin=-lim, vmax=lim, s=4, marker="s")
    kw["c"] = dev[floor]
    a1.scatter(p[floor, 0] * 1e3, p[floor, 1] * 1e3, **kw)
    a1.set(xlabel="x (CT) [mm]", ylabel="y (CT) [mm]", title="floor, top view", aspect="equal")
    wall = ~floor
    kw["c"] = dev[wall]
    sc = a2.scatter(u[wall] * 1e3, p[wall, 2] * 1e3, **kw)
    a2.set(xlabel="around the walls (y- side, x+, y+, x-) [mm]", ylabel="z (CT) [mm]",
           title="walls, unrolled")
    fig.colorbar(sc, ax=(a1, a2), label="deviation along the normal [mm] (+ bone left, "
                 "- overcut)")
    fig.suptitle("cut cavity against the plan (plant ground truth)")
    fig.savefig(out_dir / "cavity_deviation.png", dpi=110)
    plt.close(fig)
    return {"cavity_deviation": "cavity_deviation.png"}
