"""Kinematics of the plant: FK(IK(x)) = x, Jacobians against finite differences."""

from __future__ import annotations

import math

import numpy as np
import pytest

from plant import Plant, PlantConfig
from plant import kinematics as K

L1, L2 = 0.425, 0.375
TOOLS = [(0.0, 0.0, 0.25), (0.0, 0.0, 0.28), (0.004, -0.003, 0.26)]


def _random_pose(rng: np.random.Generator, t: tuple[float, float, float]) -> tuple:
    """A reachable pose: pick joints (away from the singular straight arm), run FK."""
    q = (rng.uniform(-2.5, 2.5), rng.uniform(0.15, 2.6) * rng.choice([-1, 1]),
         rng.uniform(0.2, 0.6), rng.uniform(-3, 3), rng.uniform(-1.4, 1.4))
    return K.forward(q, L1, L2, t), q


@pytest.mark.parametrize("t", TOOLS)
def test_fk_of_ik_is_identity_both_branches(t: tuple[float, float, float]) -> None:
    rng = np.random.default_rng(7)
    for _ in range(300):
        pose, q = _random_pose(rng, t)
        for elbow in (1, -1):
            qi = K.inverse(pose, L1, L2, t, elbow)
            assert (qi[1] > 0) == (elbow > 0)
            back = K.forward(qi, L1, L2, t)
            assert np.allclose(back[:3], pose[:3], atol=1e-10)
            assert math.isclose(back[3], pose[3], abs_tol=1e-10)
            assert math.isclose(back[4], pose[4], abs_tol=1e-12)
        # the branch the pose came from gives back the same joints (angles mod 2 pi)
        qi = K.inverse(pose, L1, L2, t, 1 if q[1] > 0 else -1)
        d = np.array(qi) - np.array(q)
        d[[0, 1, 3]] = (d[[0, 1, 3]] + math.pi) % (2 * math.pi) - math.pi
        assert np.abs(d).max() < 1e-9


def test_ik_rejects_unreachable() -> None:
    with pytest.raises(ValueError):
        K.inverse((1.2, 0.0, 0.3, 0.0, 0.0), L1, L2, TOOLS[0], 1)


def test_architecture_convention_pitch_zero_points_down() -> None:
    r = K.flange_rotation(0.3, 0.0)
    assert np.allclose(np.array(r)[:, 2], (0, 0, -1))
    # closed form at q = 0: W = (L1 + L2, 0, z), tool straight below W
    p = K.tool_point((0.0, 0.0, 0.4, 0.0, 0.0), L1, L2, (0.0, 0.0, 0.25))
    assert np.allclose(p, (0.8, 0.0, 0.15))


@pytest.mark.parametrize("t", TOOLS)
def test_jacobians_match_finite_differences(t: tuple[float, float, float]) -> None:
    rng = np.random.default_rng(3)
    eps = 1e-6
    for _ in range(50):
        q = np.array(_random_pose(rng, t)[1])
        jt = np.array(K.tip_jacobian(q, L1, L2, t))
        jp = np.array(K.pose_jacobian(q, L1, L2, t))
        fd_t = np.zeros((3, 5))
        fd_p = np.zeros((5, 5))
        for i in range(5):
            dq = np.zeros(5)
            dq[i] = eps
            fd_t[:, i] = (np.array(K.tool_point(q + dq, L1, L2, t))
                          - np.array(K.tool_point(q - dq, L1, L2, t))) / (2 * eps)
            fd_p[:, i] = (np.array(K.forward(q + dq, L1, L2, t))
                          - np.array(K.forward(q - dq, L1, L2, t))) / (2 * eps)
        assert np.abs(jt - fd_t).max() < 1e-8
        assert np.abs(jp - fd_p).max() < 1e-8


def test_plant_truth_uses_the_convention_with_true_geometry() -> None:
    from dataclasses import replace

    from plant.config import ErrorSpec
    cfg = PlantConfig(errors=ErrorSpec(l1_m=0.001, l2_m=-0.0005,
                                       tool_offset_m=(0.0, 0.0005, 0.001)))
    q0 = (0.3, 1.2, 0.45, -0.4, 0.2)
    cfg = replace(cfg, initial_q=q0)
    tr = Plant(cfg, np.random.default_rng(0)).truth()
    expect = K.tool_point(q0, 0.426, 0.3745, (0.0, 0.0005, 0.251))
    assert np.allclose(tr.tip_rigid_m, expect, atol=1e-12)
    assert math.isclose(tr.yaw_rad, 0.3 + 1.2 - 0.4)


def test_scara_inertia_matches_point_masses() -> None:
    # Two point masses (I = 0) at the link ends: M from the velocity of the masses.
    m1, m2 = 3.0, 2.0
    t2 = 0.7
    m11, m12, m22 = K.scara_inertia(t2, m1, L1, 0.0, m2, L2, 0.0, L1)
    # kinetic energy for qd = (1, 0), (0, 1), (1, 1) by hand
    def ke(w1: float, w2: float) -> float:
        v1 = L1 * w1
        # velocity of mass 2: |w1 x r1 + (w1 + w2) x r2| with angle t2 between links
        vx = -L1 * w1 * 0.0 - L2 * (w1 + w2) * math.sin(t2)
        vy = L1 * w1 + L2 * (w1 + w2) * math.cos(t2)
        return 0.5 * m1 * v1 ** 2 + 0.5 * m2 * (vx * vx + vy * vy)
    assert math.isclose(0.5 * m11, ke(1, 0))
    assert math.isclose(0.5 * m22, ke(0, 1))
    assert math.isclose(0.5 * (m11 + 2 * m12 + m22), ke(1, 1))
