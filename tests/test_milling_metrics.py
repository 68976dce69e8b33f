"""Cavity metrics against swept-sphere records whose errors are known by construction."""

from __future__ import annotations

import numpy as np
import pytest

from firmware.cutpath import Cavity, CtPose, cut_path
from harness.milling_metrics import cavity_errors, cavity_sdf, path_progress, reversal_zone

R = 0.003
CAV = Cavity((0.0, 0.0, 0.0), (0.014, 0.010, 0.009), R)   # top 1 mm above the bone
POSE = CtPose(translation_m=(0.5, -0.02, 0.05))
BONE_LO = np.array([0.49, -0.03, 0.03])
BONE_HI = np.array([0.52, 0.0, 0.058])                      # bone top at CT z = 8 mm


def dense_sweep(shift=(0.0, 0.0, 0.0), step=2.0e-4, layer=1.0e-3, stepover=1.0e-3):
    """Removal spheres every `step` along the cut path, translated by `shift` (m)."""
    pts = np.array([POSE.apply(p) for p in cut_path(CAV, R, layer, stepover, 0.002)])
    out = []
    for a, b in zip(pts[:-1], pts[1:], strict=True):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / step)))
        out.extend(a + (b - a) * k / n for k in range(n))
    c = np.array(out) + np.asarray(shift)
    return np.column_stack([c, np.full(len(c), R)])


def test_sdf_is_the_firmware_cavity_sdf():
    rng = np.random.default_rng(1)
    p_ct = rng.uniform(-0.005, 0.02, (200, 3))
    p_base = p_ct + np.asarray(POSE.translation_m)
    want = np.array([CAV.sdf(tuple(p)) for p in p_ct])
    assert cavity_sdf(CAV, POSE, p_base) == pytest.approx(want, abs=1e-12)


def test_exact_sweep_has_no_overcut_and_only_scallop_undercut():
    e = cavity_errors(dense_sweep(), CAV, POSE, BONE_LO, BONE_HI)
    cusp_mm = (R - np.sqrt(R * R - 0.0005 ** 2)) * 1e3        # 1 mm passes
    assert e.overcut_mm < 0.02
    assert e.undercut_mm < cusp_mm + 0.25                      # + the 0.2 mm grid
    assert e.cavity_rms_mm < 0.15


@pytest.mark.parametrize("shift_mm", [0.3, 0.8])
def test_shifted_sweep_overcuts_by_the_shift(shift_mm):
    """The whole cut moved sideways: the far wall is overcut by the shift, the near wall left
    standing by about as much."""
    e = cavity_errors(dense_sweep((shift_mm * 1e-3, 0.0, 0.0)), CAV, POSE, BONE_LO, BONE_HI)
    assert e.overcut_mm == pytest.approx(shift_mm, abs=0.03)
    assert e.undercut_mm == pytest.approx(shift_mm, abs=0.25)
    assert e.cavity_rms_mm > 0.25 * shift_mm


def test_spheres_above_the_bone_do_not_count():
    """A burr high above the bone cuts nothing, however far outside the cavity it is."""
    air = np.array([[0.507, -0.015, 0.07, R]])
    e = cavity_errors(np.vstack([dense_sweep(), air]), CAV, POSE, BONE_LO, BONE_HI)
    assert e.overcut_mm < 0.02


def test_progress_follows_a_zigzag_forward():
    path = np.array([[0, 0, 0], [0.01, 0, 0], [0.01, 0.002, 0], [0, 0.002, 0]], dtype=float)
    s = np.linspace(0, 0.022, 300)
    # Points along the path with 0.1 mm of noise across it.
    rng = np.random.default_rng(0)
    pts = []
    for v in s:
        if v <= 0.01:
            p = [v, 0, 0]
        elif v <= 0.012:
            p = [0.01, v - 0.01, 0]
        else:
            p = [0.01 - (v - 0.012), 0.002, 0]
        pts.append(p)
    pts = np.array(pts) + rng.normal(0, 1e-4, (len(s), 3)) * [0, 0, 1]  # off the plane
    prog = path_progress(pts, path)
    assert np.abs(prog - s).max() < 3e-4


def test_progress_through_a_ramp_and_its_line_run_back():
    """A ramp down along a line followed by the same line at the lower level: away from the
    turn-back the progress never decreases, and it ends at the path's length."""
    path = np.array([[0, 0, 0.002], [0.006, 0, 0], [0, 0, 0]], dtype=float)
    ramp = np.linalg.norm(path[1] - path[0])
    s = np.linspace(0, ramp + 0.006, 400)
    pts = []
    for v in s:
        if v <= ramp:
            pts.append(path[0] + (path[1] - path[0]) * v / ramp)
        else:
            pts.append(path[1] + (path[2] - path[1]) * (v - ramp) / 0.006)
    pts = np.array(pts) + [0.0, 5e-5, 0.0]           # 0.05 mm off the path, sideways
    prog = path_progress(pts, path)
    zone = reversal_zone(pts, path)
    assert 0 < zone.sum() < len(pts) // 4
    assert np.diff(prog)[~zone[1:]].min() >= -1e-12
    assert prog[-1] == pytest.approx(ramp + 0.006, abs=1e-4)
    assert not reversal_zone(pts, np.array([[0, 0, 0], [0.01, 0, 0], [0.01, 0.002, 0]])).any()


def reference_progress(tip: np.ndarray, path: np.ndarray) -> np.ndarray:
    """The walk of `path_progress` written as a plain loop: per sample, advance the segment
    while the next one is nearer, then project on it."""
    lengths = np.linalg.norm(np.diff(path, axis=0), axis=1)

    def project(p, k):
        a, ab = path[k], path[k + 1] - path[k]
        u = float(np.clip((p - a) @ ab / max(float(ab @ ab), 1e-30), 0.0, 1.0))
        return u, float(np.linalg.norm(a + u * ab - p))

    out, k = [], 0
    for p in tip:
        u, d = project(p, k)
        while k + 1 < len(lengths):
            u2, d2 = project(p, k + 1)
            if d2 >= d:
                break
            k, u, d = k + 1, u2, d2
        out.append(lengths[:k].sum() + u * lengths[k])
    return np.array(out)


@pytest.mark.parametrize("noise_m", [5e-5, 5e-4, 3e-3])
def test_progress_matches_the_plain_walk_on_a_cut_path(noise_m):
    """On the cavity's real cut path (ramps, lines run back, contours), tips along it with
    noise up to the burr's radius, and more samples than one table chunk."""
    path = np.array([POSE.apply(p) for p in cut_path(CAV, R, 0.002, 0.003, 0.002, 0.001,
                                                     0.0015)])
    rng = np.random.default_rng(5)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    s = np.sort(rng.uniform(0.0, arc[-1], 9000))
    tip = np.column_stack([np.interp(s, arc, path[:, j]) for j in range(3)])
    tip += rng.normal(0.0, noise_m, tip.shape)
    assert path_progress(tip, path) == pytest.approx(reference_progress(tip, path), abs=1e-12)
