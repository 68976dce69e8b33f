"""Time warp (paper 5.1-5.3): R and Q, never backwards, no velocity steps, the Q limit."""

from __future__ import annotations

import math

import numpy as np
import pytest

from firmware.timewarp import TimeWarp, WarpLimits, derive_gains, stiffness_along
from firmware.trajectory import plan_line

T = 0.0182
LIM = WarpLimits(max_force_n=30.0, tool_stiffness_n_per_m=1.5e5, period_s=T, v_max_m_s=0.03,
                 a_max_m_s2=0.5)


def rigid_obstacle_forces(gains, lim, steps=400):
    """The one-step map against a rigid wall met at full speed, written out independently:
    F' = F + k T v (1 - exp(-R (MaxForce - F)))."""
    f, out = 0.0, []
    for _ in range(steps):
        f = f + lim.tool_stiffness_n_per_m * lim.period_s * gains.v_m_s * (
            1.0 - math.exp(-gains.r_per_n * (lim.max_force_n - min(f, lim.max_force_n))))
        out.append(f)
    return np.array(out)


@pytest.mark.parametrize("lim", [
    LIM,
    WarpLimits(35.6, 3.0e5, T, 0.02, 0.2),
    WarpLimits(20.0, 4.0e4, 0.01, 0.05, 0.1),   # deceleration-limited
    WarpLimits(50.0, 1.0e5, T, 0.002, 1.0),     # the requested speed is the limit
])
def test_gains_keep_rigid_contact_at_or_below_max_force(lim):
    """With the derived R the force against a rigid wall rises to MaxForce without ever
    passing it, and the warp's own deceleration stays within a_max."""
    g = derive_gains(lim)
    f = rigid_obstacle_forces(g, lim)
    assert f.max() <= lim.max_force_n * (1 + 1e-12)
    assert f[-1] > 0.99 * lim.max_force_n
    assert g.v_m_s <= lim.v_max_m_s
    assert g.v_m_s <= lim.max_force_n / (lim.tool_stiffness_n_per_m * lim.period_s) * (1 + 1e-12)
    # Deceleration along the wall approach: path speed v (1 - exp(-R (Fm - F))).
    v = g.v_m_s * (1.0 - np.exp(-g.r_per_n * (lim.max_force_n - np.concatenate([[0.0], f]))))
    assert -np.diff(v).max() / lim.period_s <= lim.a_max_m_s2 * 1.05
    assert g.eps == pytest.approx(math.exp(-g.r_per_n * lim.max_force_n))
    assert g.eps <= math.exp(-1.0) * (1 + 1e-12)


def test_a_larger_r_overshoots():
    """The stability bound is tight: 30 % more R than derived and the same wall overshoots."""
    g = derive_gains(LIM)
    hot = type(g)(g.v_m_s, g.a_m_s2, 1.3 * g.r_per_n, g.q_n_per_s, g.eps)
    f, overshoot = 0.0, False
    for _ in range(400):
        f = f + LIM.tool_stiffness_n_per_m * T * hot.v_m_s * (
            1.0 - math.exp(-hot.r_per_n * (LIM.max_force_n - f)))
        overshoot |= f > LIM.max_force_n
        f = min(f, LIM.max_force_n + 50)
    assert overshoot


def test_warped_time_never_goes_backwards():
    """Any force sequence (noise, over MaxForce, negative) advances warped time by 0..dt."""
    rng = np.random.default_rng(7)
    w = TimeWarp(derive_gains(LIM), LIM.max_force_n, T)
    prev = w.warped_s
    for f in rng.uniform(-20.0, 80.0, 2000):
        d = w.step(float(f))
        assert 0.0 <= d <= T
        assert w.warped_s >= prev
        prev = w.warped_s
    assert w.delay_s == pytest.approx(w.time_s - w.warped_s)


def test_delay_is_the_sum_of_the_rates():
    """D is the sum over periods of exp(-R (MaxForce - F)) dt, from D(F(0)) = 0."""
    g = derive_gains(LIM)
    w = TimeWarp(g, LIM.max_force_n, T)
    forces = [0.0, 5.0, 12.0, 29.0, 31.0, 29.0]
    assert w.delay_s == 0.0
    for f in forces:
        w.step(f)
    expect = sum(math.exp(-g.r_per_n * (30.0 - min(f, 30.0))) * T for f in forces)
    assert w.delay_s == pytest.approx(expect, rel=1e-12)


def test_force_decrease_is_limited_to_q():
    """A drop of drag from MaxForce to zero reaches the warp at Q per second, and the rise
    of force passes at once."""
    g = derive_gains(LIM)
    w = TimeWarp(g, LIM.max_force_n, T)
    w.step(30.0)
    seen = []
    for _ in range(5):
        w.step(0.0)
        seen.append(w.force_n)
    expect = [max(30.0 - g.q_n_per_s * T * (k + 1), 0.0) for k in range(5)]
    assert seen == pytest.approx(expect)
    w.step(25.0)
    assert w.force_n == 25.0


def _velocities(traj, warp, forces):
    """Set-point path speeds per tick (m/s) of `traj` run at the warped time."""
    tau, pts = 0.0, [traj.at(0.0)[:3]]
    for f in forces:
        tau += warp.step(f)
        pts.append(traj.at(tau)[:3])
    p = np.array(pts)
    return np.linalg.norm(np.diff(p, axis=0), axis=1) / T


@pytest.mark.parametrize("force", [0.0, 8.0, 20.0, 28.0])
def test_no_velocity_step_at_phase_boundaries(force):
    """At any steady force the set-point speed changes per tick by at most a_max * T, also
    across the accel / cruise / decel boundaries."""
    g = derive_gains(LIM)
    traj = plan_line((0.5, 0.0, 0.1, 0.0, 0.0), (0.52, 0.005, 0.1, 0.0, 0.0), g.v_m_s, g.a_m_s2)
    v = _velocities(traj, TimeWarp(g, LIM.max_force_n, T), [force] * 4000)
    assert v.max() > 0.0
    assert np.abs(np.diff(v)).max() <= g.a_m_s2 * T * (1 + 1e-6)
    assert v[-1] == 0.0


def test_leaving_hard_bone_accelerates_within_the_q_limit():
    """Held at MaxForce (almost stopped) in hard bone, then the drag vanishes: the speed
    grows per tick by no more than a_max * T (the bound Q was derived for)."""
    lim = WarpLimits(30.0, 1.5e5, T, 0.03, 0.1)  # a gentle robot: Q binds
    g = derive_gains(lim)
    traj = plan_line((0.5, 0.0, 0.1, 0.0, 0.0), (0.6, 0.0, 0.1, 0.0, 0.0), g.v_m_s, g.a_m_s2)
    forces = [0.0] * 40 + [29.9] * 60 + [0.0] * 60
    v = _velocities(traj, TimeWarp(g, lim.max_force_n, T), forces)
    after = np.diff(v[99:])
    assert after.max() > 0.0                       # it does speed up again
    assert after.max() <= g.a_m_s2 * T * (1 + 1e-6)
    # Without the Q limit the same drop would jump the speed far beyond it.
    unlimited = type(g)(g.v_m_s, g.a_m_s2, g.r_per_n, 1e12, g.eps)
    v2 = _velocities(traj, TimeWarp(unlimited, lim.max_force_n, T), forces)
    assert np.diff(v2[99:]).max() > 2.5 * g.a_m_s2 * T


def test_disabled_warp_is_plain_time():
    """fcv off: the warp returns dt whatever the force (constant feed)."""
    w = TimeWarp(derive_gains(LIM), LIM.max_force_n, T, enabled=False)
    assert all(w.step(f) == T for f in (0.0, 29.0, 100.0))
    assert w.delay_s == 0.0


K_DIAG = (5.0e4, 2.5e4, 8.5e5)  # the mill defaults: soft across the arm, stiff along z


def held_fast_forces(direction, k_set, steps=400):
    """A tool held fast by a rigid obstacle, its commanded point moving along `direction` at the
    warp's speed: the force vector is K d s for the advance s (diagonal K = K_DIAG), the warp
    reads its magnitude.  Gains derived for the stiffness `k_set`."""
    d = np.asarray(direction, float) / np.linalg.norm(direction)
    g = derive_gains(WarpLimits(30.0, k_set, T, 0.03, 0.5))
    s, out = 0.0, []
    for _ in range(steps):
        f = float(np.linalg.norm(np.asarray(K_DIAG) * d * s))
        s += T * g.v_m_s * (1.0 - math.exp(-g.r_per_n * (30.0 - min(f, 30.0))))
        out.append(float(np.linalg.norm(np.asarray(K_DIAG) * d * s)))
    return np.array(out)


@pytest.mark.parametrize("direction", [(1, 0, 0), (0, -1, 0), (0, 0, -1), (0.986, 0, -0.164),
                                       (0.6, 0.8, 0), (-0.3, 0.2, 0.93)])
def test_direction_stiffness_keeps_a_held_tool_at_or_below_max_force(direction):
    """Gains derived per direction for |K d| bring the force on a tool held fast to MaxForce
    without passing it, along an axis, a ramp or any slant."""
    f = held_fast_forces(direction, stiffness_along(K_DIAG, direction))
    assert f.max() <= 30.0 * (1 + 1e-9)
    assert f[-1] > 0.99 * 30.0


def test_the_lateral_stiffness_alone_overshoots_on_a_ramp():
    """A ramp of 1 in 6 (a layer's entry) is planned for its lateral stiffness only: the z
    component it touches makes the force pass MaxForce (the plunge that oscillated)."""
    ramp = (0.986, 0.0, -0.164)
    assert held_fast_forces(ramp, K_DIAG[0]).max() > 30.0 * 1.05


def test_stiffness_along_is_the_held_force_per_advance():
    """|K d| for the unit direction, independent of the vector's length; the axes give their
    own stiffness; no direction, the stiffest."""
    rng = np.random.default_rng(3)
    for _ in range(20):
        d = rng.normal(size=3)
        u = d / np.linalg.norm(d)
        expect = float(np.linalg.norm(np.diag(K_DIAG) @ u))
        assert stiffness_along(K_DIAG, tuple(5.0 * d)) == pytest.approx(expect, rel=1e-12)
        # Between the projection d^T K d and the stiffest axis.
        assert float(u @ np.diag(K_DIAG) @ u) <= expect <= max(K_DIAG)
    assert [stiffness_along(K_DIAG, tuple(e)) for e in np.eye(3)] == list(K_DIAG)
    assert stiffness_along(K_DIAG, (0.0, 0.0, 0.0)) == max(K_DIAG)


def test_limits_reject_nonsense():
    with pytest.raises(ValueError, match="tool_stiffness_n_per_m"):
        WarpLimits(30.0, 0.0, T, 0.01, 0.5)
