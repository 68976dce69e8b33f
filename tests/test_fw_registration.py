"""Point registration and its error predictions against independent computations."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from firmware import kinematics as kin
from firmware.calibration import pivot_fit
from firmware.registration import predicted_tre, register_points, rigid_fit


def test_rigid_fit_matches_scipy_on_noisy_points_and_recovers_exact_transforms() -> None:
    rng = np.random.default_rng(21)
    for _ in range(50):
        p = rng.uniform(-0.05, 0.05, (3, 3))
        r_true = Rotation.random(random_state=rng)
        t = rng.uniform(-1, 1, 3)
        q = r_true.apply(p) + t
        r, tt = rigid_fit(p, q)
        assert np.allclose(r, r_true.as_matrix(), atol=1e-9) and np.allclose(tt, t, atol=1e-9)
        qn = q + rng.normal(0.0, 2e-4, q.shape)
        r, _ = rigid_fit(p, qn)
        ref, _ = Rotation.align_vectors(qn - qn.mean(0), p - p.mean(0))  # Kabsch (scipy)
        assert np.allclose(r, ref.as_matrix(), atol=1e-8)
        assert np.linalg.det(r) == pytest.approx(1.0)


def test_reflection_case_still_gives_a_rotation() -> None:
    """Mirrored points: the best orthogonal fit is a reflection; the fit must stay proper."""
    p = np.array([[0.0, 0.0, 0.0], [0.06, 0.0, 0.0], [0.0, 0.08, 0.0], [0.02, 0.02, 0.01]])
    q = p * np.array([1.0, 1.0, -1.0])
    r, _ = rigid_fit(p, q)
    assert np.linalg.det(r) == pytest.approx(1.0)
    assert np.allclose(r @ r.T, np.eye(3), atol=1e-12)


def test_fre_and_predicted_tre_against_monte_carlo() -> None:
    """Fitzpatrick's TRE formula against a simulation of the same fiducials and FLE."""
    rng = np.random.default_rng(4)
    p = np.array([[0.53, -0.04, 0.005], [0.59, 0.0, 0.005], [0.53, 0.04, 0.005]]) - [0.56, 0, 0]
    target = np.array([0.0, 0.0, -0.03])
    fle = 1e-4
    tres, fres = [], []
    for _ in range(1500):
        q = p + rng.normal(0.0, fle / np.sqrt(3.0), p.shape)  # isotropic, RMS fle
        reg = register_points(p, q)
        tres.append(np.sum((reg.apply(target) - target) ** 2))
        fres.append(reg.fre_m ** 2)
    assert np.sqrt(np.mean(fres)) == pytest.approx(fle * np.sqrt(1 - 2 / 3), rel=0.06)
    assert np.sqrt(np.mean(tres)) == pytest.approx(predicted_tre(p, target, fle), rel=0.1)


def test_pivot_fit_recovers_the_tool_offset_error() -> None:
    """c_i = c - R_i e from an independent forward model of the searches."""
    rng = np.random.default_rng(2)
    c = np.array([0.45, -0.25, 0.1215])
    e = rng.uniform(-0.002, 0.002, 3)
    rots = [kin.rotation(y, p) for y, p in ((0.0, 0.0), (2.0, 0.0), (0.0, 0.35), (-2.0, 0.35))]
    found = [c - r @ e + rng.normal(0.0, 5e-6, 3) for r in rots]
    c_fit, e_fit, res = pivot_fit(rots, found)
    assert np.allclose(e_fit, e, atol=5e-5) and np.allclose(c_fit, c, atol=5e-5)
    assert res < 2e-5
    with pytest.raises(ValueError):
        pivot_fit([kin.rotation(y, 0.0) for y in (0.0, 1.0, 2.0)], found[:3])
