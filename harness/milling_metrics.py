"""Milling metrics from the plant's ground truth (docs/milling.md "Metrics").

Inputs are the plant's record of where the spinning burr removed bone (`Plant.bone_swept()`:
burr centre and radius at every removal), the true tip and true force series, the planned cavity
(CT frame) and the true CT -> base pose.  Nothing here reads firmware state.

* `overcut_mm`: the farthest any removal sphere reached outside the planned cavity, counting
  only the part of the sphere inside the bone block (a burr above the bone cuts nothing).
* `undercut_mm`: the deepest point inside the planned cavity (and inside the bone) that no
  removal sphere reached, measured from the planned surface.
* `cavity_rms_mm`: RMS over the planned surface (inside the bone) of the signed deviation of
  the cut surface along the surface normal, positive where bone is left.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from firmware.cutpath import Cavity, CtPose

GRID_M = 2.0e-4  # sampling of the planned cavity for undercut and RMS
# Surface band |s| <= this: the grid sits GRID_M / 2 off the box faces, so planar walls and the
# floor lie exactly on the band's edge; the margin keeps them in despite rounding.
SURFACE_BAND_M = 0.5 * GRID_M + 1e-9
REVERSAL_TOL_M = 3.0e-4    # reversal_zone: segments closer than this are not told apart


def to_ct(pose: CtPose, p_base: np.ndarray) -> np.ndarray:
    """Base-frame points (n, 3) in the CT frame of `pose` (CT -> base): R^T (p - t)."""
    r = np.asarray(pose.rotation, dtype=float)
    return (np.asarray(p_base, dtype=float).reshape(-1, 3) - np.asarray(pose.translation_m)) @ r


def cavity_sdf(cavity: Cavity, pose: CtPose, p_base: np.ndarray) -> np.ndarray:
    """Signed distance (m, negative inside) of base-frame points (n, 3) from the cavity
    (`Cavity.sdf`, open upwards)."""
    p = to_ct(pose, p_base)
    lo, hi = np.asarray(cavity.lo_m), np.asarray(cavity.hi_m)
    rc = cavity.corner_radius_m
    q = np.abs(p - 0.5 * (lo + hi)) - (0.5 * (hi - lo) - rc)
    q[:, 2] = lo[2] + rc - p[:, 2]
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
    return outside + np.minimum(q.max(axis=1), 0.0) - rc


def _unit_directions(n: int = 400) -> np.ndarray:
    """Nearly uniform unit vectors (Fibonacci sphere)."""
    k = np.arange(n) + 0.5
    phi = np.arccos(1.0 - 2.0 * k / n)
    theta = math.pi * (1.0 + 5.0 ** 0.5) * k
    return np.column_stack([np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi),
                            np.cos(phi)])


@dataclass(frozen=True)
class CavityErrors:
    """Cut cavity against the planned one (mm)."""

    overcut_mm: float
    undercut_mm: float
    cavity_rms_mm: float
    removal_spheres: int


def cavity_errors(swept: np.ndarray, cavity: Cavity, pose: CtPose, bone_lo_m: np.ndarray,
                  bone_hi_m: np.ndarray) -> CavityErrors:
    """Overcut, undercut and RMS deviation of the swept burr volume (rows x, y, z, r).  With
    nothing swept the undercut is the planned cavity's depth in the bone (the whole cavity is
    left) and the RMS is NaN."""
    swept = np.asarray(swept, dtype=float).reshape(-1, 4)
    lo, hi = np.asarray(bone_lo_m, float), np.asarray(bone_hi_m, float)
    # Overcut: points on each removal sphere that lie in the bone block, judged by the sdf.
    # A sphere reaches at most sdf(centre) + r outside (the sdf is 1-Lipschitz), so spheres
    # are visited by that bound, and the search stops once no bound beats the worst found.
    dirs = _unit_directions()
    bound = cavity_sdf(cavity, pose, swept[:, :3]) + swept[:, 3]
    order = np.argsort(-bound)
    over = 0.0
    for start in range(0, len(order), 256):
        chunk = order[start:start + 256]
        if bound[chunk[0]] <= over:
            break
        c = swept[chunk]
        pts = (c[:, None, :3] + c[:, 3, None, None] * dirs[None]).reshape(-1, 3)
        inside = np.all((pts >= lo) & (pts <= hi), axis=1)
        if inside.any():
            over = max(over, float(cavity_sdf(cavity, pose, pts[inside]).max()))
    pts, s, d = deviation_samples(swept, cavity, pose, lo, hi)
    uncut = (d > 0.0) & (s < 0.0)
    under = float((-s[uncut]).max()) if uncut.any() else 0.0
    surface = np.abs(s) <= SURFACE_BAND_M
    dev = d[surface] - s[surface]     # where the cut surface lies along the normal
    rms = (float(np.sqrt(np.mean(dev * dev))) if surface.any() and len(swept)
           else float("nan"))
    return CavityErrors(max(over, 0.0) * 1e3, under * 1e3, rms * 1e3, len(swept))


def deviation_samples(swept: np.ndarray, cavity: Cavity, pose: CtPose, bone_lo_m: np.ndarray,
                      bone_hi_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Grid samples (GRID_M) of the planned cavity inside the bone, base frame (n, 3), their
    signed distance s from the planned surface and d from the swept volume (m, > 0 where no
    removal sphere reached; infinite with none).  On the surface (|s| <= SURFACE_BAND_M) the
    cut surface lies d - s along the normal: positive where bone is left."""
    swept = np.asarray(swept, dtype=float).reshape(-1, 4)
    lo, hi = np.asarray(bone_lo_m, float), np.asarray(bone_hi_m, float)
    c_lo, c_hi = np.asarray(cavity.lo_m), np.asarray(cavity.hi_m)
    axes = [np.arange(c_lo[a] + 0.5 * GRID_M, c_hi[a], GRID_M) for a in range(3)]
    g = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    rot = np.asarray(pose.rotation, dtype=float)
    pts = g @ rot.T + np.asarray(pose.translation_m)
    pts = pts[np.all((pts >= lo) & (pts <= hi), axis=1)]
    s = cavity_sdf(cavity, pose, pts)
    keep = s <= SURFACE_BAND_M
    pts, s = pts[keep], s[keep]
    if len(swept) == 0:
        return pts, s, np.full(len(s), np.inf)
    dist, idx = cKDTree(swept[:, :3]).query(pts)
    return pts, s, dist - swept[idx, 3]


def path_progress(tip: np.ndarray, path: np.ndarray) -> np.ndarray:
    """Arc length (m) along the polyline `path` of each tip sample, following the samples in
    order: the current segment only ever advances, to the next one when the tip is nearer to
    it.  Where the path turns back on itself (a ramp followed by its line run back) the
    projection is ambiguous within the tracking error: `reversal_zone` marks those samples.

    Every sample's projection on every segment is computed at once; the walk then needs, per
    sample, only where a walk from each segment would stop (the first segment from it on whose
    successor is not nearer), so the sequential part is one table look-up per sample."""
    tip = np.asarray(tip, dtype=float).reshape(-1, 3)
    seg_a, seg_b = path[:-1], path[1:]
    ab = seg_b - seg_a
    lengths = np.linalg.norm(ab, axis=1)
    start = np.concatenate([[0.0], np.cumsum(lengths)])
    m = len(seg_a)
    out = np.empty(len(tip))
    k = 0
    for lo in range(0, len(tip), 4096):  # bounded memory: (chunk, segments) tables
        p = tip[lo:lo + 4096]
        u = np.clip(np.einsum("nkj,kj->nk", p[:, None, :] - seg_a[None], ab)
                    / np.maximum(np.einsum("kj,kj->k", ab, ab), 1e-30), 0.0, 1.0)
        dist = np.linalg.norm(seg_a[None] + u[..., None] * ab[None] - p[:, None, :], axis=2)
        # stop[i, j]: a walk at segment j stays there (the next one is not nearer, or none).
        stop = np.ones_like(dist, dtype=bool)
        stop[:, :-1] = dist[:, 1:] >= dist[:, :-1]
        # first[i, j]: the first stopping segment at or after j.
        idx = np.where(stop, np.arange(m)[None, :], m)
        first = np.minimum.accumulate(idx[:, ::-1], axis=1)[:, ::-1]
        ks = np.empty(len(p), dtype=int)
        for i in range(len(p)):
            k = int(first[i, k])
            ks[i] = k
        rows = np.arange(len(p))
        out[lo:lo + len(p)] = start[ks] + u[rows, ks] * lengths[ks]
    return out


def windowed_rates(t_s: np.ndarray, x: np.ndarray, window: int) -> tuple[np.ndarray,
                                                                           np.ndarray]:
    """Finite-difference rates of x over `window` samples: (mid times, rates)."""
    dt = t_s[window:] - t_s[:-window]
    rate = (x[window:] - x[:-window]) / (dt[:, None] if x.ndim == 2 else dt)
    return 0.5 * (t_s[window:] + t_s[:-window]), rate


def reversal_zone(tip: np.ndarray, path: np.ndarray, tolerance_m: float = REVERSAL_TOL_M
                  ) -> np.ndarray:
    """True for tip samples near a waypoint where the path turns back (by more than 90
    degrees): within the distance at which the incoming and outgoing segments are still less
    than `tolerance_m` apart (tolerance / sin of the angle between them, at most the shorter
    segment), progress along the path is not defined to better than the tracking error."""
    out = np.zeros(len(tip), dtype=bool)
    for k in range(1, len(path) - 1):
        d_in, d_out = path[k] - path[k - 1], path[k + 1] - path[k]
        l_in, l_out = float(np.linalg.norm(d_in)), float(np.linalg.norm(d_out))
        cos = float(d_in @ d_out) / (l_in * l_out)
        if cos >= 0.0:
            continue
        sin = math.sqrt(max(1.0 - cos * cos, 0.0))
        radius = min(tolerance_m / max(sin, 1e-9), l_in, l_out)
        out |= np.linalg.norm(tip - path[k], axis=1) < radius
    return out
