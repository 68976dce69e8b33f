"""Trajectory planner: phases, continuity, limits, closed form, straightness."""

from __future__ import annotations

import math

import numpy as np
import pytest

from firmware.kinematics import KinematicParams, fk, ik
from firmware.trajectory import plan_joint, plan_line


def _closed_form_trapezoid(d: float, v: float, a: float, t: float) -> float:
    """Distance along a 1-D trapezoid of length d, independent textbook formula."""
    ta = v / a
    if a * ta * ta > d:  # triangle
        ta = math.sqrt(d / a)
        v = a * ta
        tc = 0.0
    else:
        tc = (d - a * ta * ta) / v
    T = 2 * ta + tc
    if t <= 0:
        return 0.0
    if t < ta:
        return 0.5 * a * t * t
    if t < ta + tc:
        return 0.5 * a * ta * ta + v * (t - ta)
    if t < T:
        r = T - t
        return d - 0.5 * a * r * r
    return d


@pytest.mark.parametrize("dist", [0.2, 0.005])  # trapezoid and triangle
def test_line_matches_closed_form_and_limits(dist: float) -> None:
    start = (0.4, 0.1, -0.1, 0.2, 0.0)
    goal = (0.4 + dist * 0.6, 0.1 + dist * 0.8, -0.1, 0.2, 0.0)
    v, a = 0.05, 0.2
    tr = plan_line(start, goal, v, a)
    ts = np.linspace(-0.1, tr.duration_s + 0.1, 2001)
    for t in ts:
        p = np.array(tr.at(t))
        s = math.dist(p[:3], start[:3])
        assert s == pytest.approx(_closed_form_trapezoid(dist, v, a, t), abs=1e-12)
    # speed and acceleration bounds by differences
    pts = np.array([tr.at(t) for t in ts])
    dt = ts[1] - ts[0]
    spd = np.linalg.norm(np.diff(pts[:, :3], axis=0), axis=1) / dt
    assert spd.max() <= v * (1 + 1e-9)
    acc = np.abs(np.diff(spd)) / dt
    assert acc.max() <= a * 1.01
    assert tr.at(tr.duration_s) == pytest.approx(goal)
    phases = {tr.phase(t) for t in ts}
    assert {"before", "accel", "decel", "done"} <= phases
    assert ("cruise" in phases) == (dist > 0.1)


def test_continuity_at_phase_boundaries() -> None:
    tr = plan_joint((0, 0, 0, 0, 0), (1.0, -0.5, 0.02, 0.3, 0.1), (0.5,) * 5, (1.0,) * 5)
    for ph in tr.phases:
        for t in (ph.t0_s, ph.t0_s + ph.dt_s):
            eps = 1e-9
            np.testing.assert_allclose(tr.at(t - eps), tr.at(t + eps), atol=1e-8)
            np.testing.assert_allclose(tr.velocity(t - eps), tr.velocity(t + eps), atol=1e-7)


def test_joint_move_synchronised_and_within_each_limit() -> None:
    vmax, amax = (0.5, 0.6, 0.05, 1.0, 1.0), (1.0, 1.2, 0.2, 2.0, 2.0)
    q0, q1 = (0, 0, 0, 0, 0), (1.0, -0.5, 0.02, 0.3, 0.1)
    tr = plan_joint(q0, q1, vmax, amax)
    for t in np.linspace(0, tr.duration_s, 500):
        s = tr.s(t)
        expected = [a + (b - a) * s for a, b in zip(q0, q1, strict=True)]
        np.testing.assert_allclose(tr.at(t), expected, atol=1e-12)
        v = tr.velocity(t)
        assert all(abs(vi) <= lim * (1 + 1e-9) for vi, lim in zip(v, vmax, strict=False))
    assert tr.at(tr.duration_s + 1) == q1


def test_warped_time_stays_on_line() -> None:
    """Any time value (e.g. t - D(F(t))) yields a point on the segment."""
    start, goal = (0.4, 0.0, -0.1, 0.0, 0.0), (0.5, 0.1, -0.12, 0.3, 0.1)
    tr = plan_line(start, goal, 0.02, 0.1)
    d = np.array(goal) - np.array(start)
    for t in np.random.default_rng(0).uniform(0, tr.duration_s, 100):
        p = np.array(tr.at(t)) - np.array(start)
        s = tr.s(t)
        np.testing.assert_allclose(p, d * s, atol=1e-12)


def test_line_through_ik_is_straight_in_cartesian() -> None:
    params = KinematicParams()
    q0 = (0.2, 1.0, -0.1, 0.0, 0.1)
    start = fk(q0, params)
    goal = (start[0] + 0.05, start[1] - 0.03, start[2] - 0.01, start[3], start[4])
    tr = plan_line(start, goal, 0.02, 0.1)
    q = q0
    for t in np.linspace(0, tr.duration_s, 50):
        q = ik(tr.at(t), params, q)
        np.testing.assert_allclose(fk(q, params), tr.at(t), atol=1e-9)
