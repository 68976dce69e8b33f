"""Nominal kinematics: FK against an independent matrix computation, IK round trip, Jacobian."""

from __future__ import annotations

import math

import numpy as np
import pytest

from firmware import kinematics as kin

P = kin.KinematicParams(l1_m=0.35, l2_m=0.25, tool_offset_m=(0.01, -0.02, 0.25), elbow=1)


def _fk_matrices(q, p: kin.KinematicParams) -> np.ndarray:
    """docs/architecture.md written out with explicit rotation matrices."""
    t1, t2, z, roll, pitch = q
    w = np.array([p.l1_m * math.cos(t1) + p.l2_m * math.cos(t1 + t2),
                  p.l1_m * math.sin(t1) + p.l2_m * math.sin(t1 + t2), z])
    phi = t1 + t2 + roll
    rz = np.array([[math.cos(phi), -math.sin(phi), 0], [math.sin(phi), math.cos(phi), 0],
                   [0, 0, 1]])
    ry = np.array([[math.cos(pitch), 0, math.sin(pitch)], [0, 1, 0],
                   [-math.sin(pitch), 0, math.cos(pitch)]])
    rx = np.diag([1.0, -1.0, -1.0])
    return w + rz @ ry @ rx @ np.array(p.tool_offset_m)


def _random_q(rng: np.random.Generator) -> tuple[float, ...]:
    return (rng.uniform(-2, 2), rng.uniform(0.2, 2.5), rng.uniform(-0.3, 0.05),
            rng.uniform(-3, 3), rng.uniform(-1.2, 1.2))


def test_fk_matches_matrix_form() -> None:
    rng = np.random.default_rng(1)
    for _ in range(50):
        q = _random_q(rng)
        pose = kin.fk(q, P)
        np.testing.assert_allclose(pose[:3], _fk_matrices(q, P), atol=1e-12)
        assert pose[3] == pytest.approx(q[0] + q[1] + q[3])
        assert pose[4] == q[4]


def test_tool_points_down_at_zero_pitch() -> None:
    r = kin.fk_rotation((0.3, 0.5, 0.0, 0.1, 0.0), P)
    np.testing.assert_allclose(r[:, 2], [0, 0, -1], atol=1e-12)


def test_ik_round_trip() -> None:
    rng = np.random.default_rng(2)
    for _ in range(200):
        q = _random_q(rng)
        q2 = kin.ik(kin.fk(q, P), P, q_ref=q)
        np.testing.assert_allclose(q2, q, atol=1e-9)


def test_ik_unreachable() -> None:
    with pytest.raises(kin.IkError):
        kin.ik((2.0, 0.0, 0.0, 0.0, 0.0), P)


def test_jacobian_finite_differences() -> None:
    rng = np.random.default_rng(3)
    h = 1e-6
    for _ in range(20):
        q = np.array(_random_q(rng))
        j = kin.jacobian(tuple(q), P)
        num = np.zeros((5, 5))
        for k in range(5):
            dq = np.zeros(5)
            dq[k] = h
            num[:, k] = (np.array(kin.fk(tuple(q + dq), P))
                         - np.array(kin.fk(tuple(q - dq), P))) / (2 * h)
        np.testing.assert_allclose(j, num, atol=1e-7)
