"""Straight-line trajectory planner (paper section 5.1).

A move is planned once: a normalised trapezoidal profile s(t) in [0, 1] with acceleration,
constant-velocity and deceleration phases (a triangle when the move is too short to reach the
cruise speed), limited so that every axis respects its own speed and acceleration bound.  The
planner then precomputes, for every phase and every axis, the polynomial

    x_i(t) = c0[i] + c1[i] * tau + c2[i] * tau**2,    tau = t - t_phase_start

so the real-time loop only substitutes its time value into the equations of the current phase.
Every axis shares the same s(t), so any t (including a warped t - D(F(t)), section 5.2) gives a
point on the straight line between start and goal: the velocity profile can be changed without
changing the path.

Cartesian moves interpolate the tool position linearly and yaw / pitch with the same
normalised profile; joint moves interpolate all joints synchronised.  Both are `Trajectory`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

PHASES = ("accel", "cruise", "decel")


@dataclass(frozen=True)
class Phase:
    """One motion phase: start time, duration and per-axis polynomial coefficients."""

    name: str
    t0_s: float
    dt_s: float
    c0: tuple[float, ...]
    c1: tuple[float, ...]
    c2: tuple[float, ...]
    s0: float  # normalised position, speed and acceleration of the phase
    v0: float
    acc: float


@dataclass(frozen=True)
class Trajectory:
    """A planned straight-line move through n axes."""

    start: tuple[float, ...]
    goal: tuple[float, ...]
    duration_s: float
    phases: tuple[Phase, ...]
    sdot_max: float  # normalised cruise speed (1/s)
    sddot_max: float  # normalised acceleration (1/s^2)

    def _phase_at(self, t_s: float) -> Phase | None:
        for ph in self.phases:
            if t_s < ph.t0_s + ph.dt_s:
                return ph
        return None

    def phase(self, t_s: float) -> str:
        """'before', 'accel', 'cruise', 'decel' or 'done' at time t_s."""
        if t_s < 0.0:
            return "before"
        ph = self._phase_at(t_s)
        return "done" if ph is None else ph.name

    def at(self, t_s: float) -> tuple[float, ...]:
        """Set-point at time t_s (start before 0, goal after the end)."""
        if t_s <= 0.0:
            return self.start
        ph = self._phase_at(t_s)
        if ph is None:
            return self.goal
        tau = t_s - ph.t0_s
        return tuple(a + (b + c * tau) * tau for a, b, c in zip(ph.c0, ph.c1, ph.c2,
                                                                strict=True))

    def velocity(self, t_s: float) -> tuple[float, ...]:
        """Time derivative of `at` (per axis units per second)."""
        ph = self._phase_at(t_s) if t_s >= 0.0 else None
        if ph is None:
            return tuple(0.0 for _ in self.start)
        tau = t_s - ph.t0_s
        return tuple(b + 2.0 * c * tau for b, c in zip(ph.c1, ph.c2, strict=True))

    def s(self, t_s: float) -> float:
        """Normalised path parameter 0..1 from the phase's normalised equation."""
        if t_s <= 0.0:
            return 0.0
        ph = self._phase_at(t_s)
        if ph is None:
            return 1.0
        tau = t_s - ph.t0_s
        return ph.s0 + ph.v0 * tau + 0.5 * ph.acc * tau * tau


def _profile(sdot_max: float, sddot_max: float) -> tuple[float, float, float]:
    """Trapezoid for s: 0 -> 1: (t_accel, t_cruise, peak speed).  Triangle if short."""
    t_a = sdot_max / sddot_max
    if sddot_max * t_a * t_a >= 1.0:  # accel + decel distance would exceed the whole move
        t_a = math.sqrt(1.0 / sddot_max)
        return t_a, 0.0, sddot_max * t_a
    return t_a, (1.0 - sddot_max * t_a * t_a) / sdot_max, sdot_max


def plan_synchronised(start: Sequence[float], goal: Sequence[float],
                      v_max: Sequence[float], a_max: Sequence[float]) -> Trajectory:
    """All axes along one normalised trapezoid, each within its own |v| and |a| bound."""
    start_t = tuple(float(v) for v in start)
    goal_t = tuple(float(v) for v in goal)
    n = len(start_t)
    if not (len(goal_t) == len(v_max) == len(a_max) == n):
        raise ValueError("start, goal, v_max and a_max must have the same length")
    delta = [g - s for s, g in zip(start_t, goal_t, strict=True)]
    sdot, sddot = math.inf, math.inf
    for d, v, a in zip(delta, v_max, a_max, strict=True):
        if abs(d) > 1e-15:
            if v <= 0.0 or a <= 0.0:
                raise ValueError("speed and acceleration limits must be positive")
            sdot = min(sdot, v / abs(d))
            sddot = min(sddot, a / abs(d))
    if math.isinf(sdot):  # zero-length move
        return Trajectory(start_t, goal_t, 0.0, (), 0.0, 0.0)
    t_a, t_c, peak = _profile(sdot, sddot)
    s_a = 0.5 * sddot * t_a * t_a
    phases: list[Phase] = []

    def add(name: str, t0: float, dt: float, s0: float, v0: float, acc: float) -> None:
        phases.append(Phase(
            name, t0, dt,
            tuple(s + d * s0 for s, d in zip(start_t, delta, strict=True)),
            tuple(d * v0 for d in delta),
            tuple(d * 0.5 * acc for d in delta), s0, v0, acc))

    add("accel", 0.0, t_a, 0.0, 0.0, sddot)
    if t_c > 0.0:
        add("cruise", t_a, t_c, s_a, peak, 0.0)
    add("decel", t_a + t_c, t_a, 1.0 - s_a, peak, -sddot)
    return Trajectory(start_t, goal_t, 2.0 * t_a + t_c, tuple(phases), peak, sddot)


def plan_line(start: Sequence[float], goal: Sequence[float], v_max: float, a_max: float,
              w_max: float = 0.5, alpha_max: float = 2.0) -> Trajectory:
    """Cartesian straight line between poses (x, y, z, yaw, pitch).

    The tool point moves along the segment with path speed <= v_max [m/s] and acceleration
    <= a_max [m/s^2]; yaw and pitch follow the same normalised profile within w_max [rad/s]
    and alpha_max [rad/s^2].  Yaw is taken as given (not wrapped), so the caller decides the
    direction of a large re-orientation.
    """
    if len(start) != 5 or len(goal) != 5:
        raise ValueError("poses are (x, y, z, yaw, pitch)")
    dist = math.dist(start[:3], goal[:3])
    # Bound the path length, not each coordinate: scale the per-axis limits by direction.
    vx = [v_max * abs(g - s) / dist if dist > 0 else v_max for s, g in zip(start[:3], goal[:3],
                                                                        strict=True)]
    ax = [a_max * abs(g - s) / dist if dist > 0 else a_max for s, g in zip(start[:3], goal[:3],
                                                                        strict=True)]
    return plan_synchronised(start, goal, vx + [w_max, w_max], ax + [alpha_max, alpha_max])


def plan_joint(start: Sequence[float], goal: Sequence[float], v_max: Sequence[float],
               a_max: Sequence[float]) -> Trajectory:
    """Joint-space move, all joints synchronised (straight line in joint space)."""
    return plan_synchronised(start, goal, v_max, a_max)
