"""Damping force control (paper 1.3, Figures 1 and 2; guiding, section 4) and the Cartesian
set-point step every force verb shares.

Per RT tick, in the constraint frame C (rotation R_c, base <- C):

    e     = F_d - R_c^T w_tip                       force error (w_tip: measured wrench at the
                                                    tool point, base axes)
    v_C,i = sat( G_i * dz(e_i, db_i) )              Figure 2 per axis: dz(e, db) = sign(e) *
                                                    max(|e| - db, 0), G_i the gain
    v     = R_c v_C                                  back to base axes
    pose' = pose + T v                               discrete integration into the set-point,
    q'    = IK(pose')                                through the PC's nominal kinematics

With `nonlinear`, G_i = K_i * exp(1 - F_max / |F|), |F| the sensed force magnitude clamped to
[F_min, F_max] (section 4.2).  The moment is taken about the tool point, so orientation guiding
turns the tool about its tip.  The wrist has 5 axes: of an angular velocity only the parts
about the vertical (yaw) and about the pitch axis can be executed; the part about the tool
axis is dropped.

Plain Python (and numpy for 3x3 algebra); the verb sees the PC only as a VerbContext.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from firmware import commands as cmd
from firmware import kinematics as kin
from firmware.vec3 import cross
from firmware.verbs import Verb, VerbContext, register


def deadband_gain(e: float, gain: float, band: float) -> float:
    """Figure 2 without the saturation: zero inside +-band, slope `gain` outside it."""
    if e > band:
        return gain * (e - band)
    if e < -band:
        return gain * (e + band)
    return 0.0


def nonlinear_gain(k: float, force_mag_n: float, max_force_n: float,
                   min_force_n: float) -> float:
    """Section 4.2: K * exp(1 - MaxForce / ForceMag), ForceMag clamped to [min, MaxForce]."""
    f = min(max(force_mag_n, min_force_n), max_force_n)
    return k * math.exp(1.0 - max_force_n / f)


def saturate(v: np.ndarray, limit: float) -> np.ndarray:
    """Scale v down to norm `limit` (direction kept)."""
    n = float(np.linalg.norm(v))
    return v * (limit / n) if n > limit > 0.0 else v


def constraint_rotation(frame: str | Sequence[float], q: Sequence[float],
                        params: kin.KinematicParams) -> np.ndarray:
    """R_c (base <- constraint): identity for "world", the flange rotation for "tool", or
    a rotation given as 9 numbers row by row (checked orthonormal, det +1)."""
    if isinstance(frame, str):
        if frame == "world":
            return np.eye(3)
        if frame == "tool":
            return kin.fk_rotation(tuple(q), params)
        raise ValueError(f"frame {frame!r}: use 'world', 'tool' or 9 rotation numbers")
    r = np.asarray(frame, dtype=float)
    if r.size != 9:
        raise ValueError("frame: a rotation is 9 numbers, row by row")
    r = r.reshape(3, 3)
    if not np.allclose(r @ r.T, np.eye(3), atol=1e-6) or np.linalg.det(r) < 0.0:
        raise ValueError("frame: not a rotation (orthonormal, det +1)")
    return r


def tip_wrench_base(ctx: VerbContext) -> np.ndarray:
    """The compensated wrench at the tool point, base axes: moment moved from the sensor
    origin to the tool point (M_tip = M_s - l x F, l = tool offset - sensor offset)."""
    w = ctx.wrench_n
    t = ctx.kin.tool_offset_m
    lever = (t[0], t[1], t[2] - ctx.cfg.force.sensor_offset_m)
    lf = cross(lever, w[0:3])
    f = np.array(w[0:3])
    m = np.array((w[3] - lf[0], w[4] - lf[1], w[5] - lf[2]))
    r = kin.fk_rotation(ctx.q_cmd, ctx.kin)
    return np.concatenate([r @ f, r @ m])


def step_pose(ctx: VerbContext, pose: Sequence[float]) -> str | None:
    """Set `ctx.q_next` to the joints of `pose` (IK near q_cmd, joint limits checked);
    the reason as a string when the pose cannot be commanded (q_next left holding)."""
    try:
        q = kin.ik(tuple(pose), ctx.kin, ctx.q_cmd)
    except kin.IkError as e:
        return f"unreachable: {e}"
    for i, (lo, hi) in enumerate(ctx.cfg.joint_limits):
        if not lo <= q[i] <= hi:
            return f"joint {i} limit: {q[i]:.4f} outside [{lo}, {hi}]"
    ctx.q_next = q
    return None


def integrate(ctx: VerbContext, v: np.ndarray, w: np.ndarray) -> str | None:
    """One tick of a Cartesian velocity (tool point v, angular w, base axes) into q_next."""
    x, y, z, yaw, pitch = kin.fk(ctx.q_cmd, ctx.kin)
    dt = ctx.dt_s
    pitch_axis = (-math.sin(yaw), math.cos(yaw), 0.0)  # Rz(yaw) e_y
    wp = w[0] * pitch_axis[0] + w[1] * pitch_axis[1]
    return step_pose(ctx, (x + v[0] * dt, y + v[1] * dt, z + v[2] * dt, yaw + w[2] * dt,
                           pitch + wp * dt))


class Compensator:
    """Figure 2 per axis in the constraint frame: deadband, gain (linear or section 4.2's
    nonlinear), saturation of the linear and angular speed."""

    def __init__(self, c: cmd.FComply) -> None:
        if len(c.force_n) != 6 or len(c.gains) != 6 or len(c.deadband) != 6:
            raise ValueError("force_n, gains and deadband need 6 values")
        if any(g < 0.0 for g in c.gains) or any(d < 0.0 for d in c.deadband):
            raise ValueError("gains and deadband must be >= 0")
        if c.v_max_m_s <= 0.0 or c.w_max_rad_s <= 0.0:
            raise ValueError("v_max_m_s and w_max_rad_s must be > 0")
        if c.nonlinear and not 0.0 < c.min_force_n < c.max_force_n:
            raise ValueError("nonlinear gain needs 0 < min_force_n < max_force_n")
        self.c = c

    def velocity(self, error: np.ndarray, force_mag_n: float) -> tuple[np.ndarray, np.ndarray]:
        """(linear, angular) velocity in the constraint frame for a wrench error."""
        c = self.c
        scale = (nonlinear_gain(1.0, force_mag_n, c.max_force_n, c.min_force_n)
                 if c.nonlinear else 1.0)
        out = np.array([deadband_gain(float(error[i]), c.gains[i] * scale, c.deadband[i])
                        for i in range(6)])
        return saturate(out[0:3], c.v_max_m_s), saturate(out[3:6], c.w_max_rad_s)


@register("fcomply")
class FComplyVerb(Verb):
    """`fcomply`: damping force control for a duration (or until settled)."""

    states = ("servo",)
    needs_servo = True
    moves = True

    def start(self, ctx: VerbContext) -> bool:
        c = self.command
        try:
            self.comp = Compensator(c)
            if isinstance(c.frame, str) and c.frame == "tool":
                # The tool frame at the start: a frame that turned with the tool would turn
                # the desired force with every orientation correction.
                self.rc = constraint_rotation("tool", ctx.q_cmd, ctx.kin)
            else:
                self.rc = constraint_rotation(c.frame, ctx.q_cmd, ctx.kin)
        except ValueError as e:
            self.reason = str(e)
            return False
        if c.duration_s <= 0.0:
            self.reason = "duration_s must be > 0"
            return False
        self.fd = np.asarray(c.force_n, dtype=float)
        self.active = np.asarray(c.gains) > 0.0
        self.t_s = 0.0
        self.settled_s = 0.0
        self.settled = False
        return True

    def error(self, ctx: VerbContext) -> np.ndarray:
        """Desired minus applied wrench, constraint-frame axes.  Both are what the tool exerts
        on the world (minus the sensed wrench of the world on the tool): pressing down on a
        surface with 5 N is F_d = (0, 0, -5) in the world frame."""
        w = tip_wrench_base(ctx)
        rt = self.rc.T
        applied = -np.concatenate([rt @ w[0:3], rt @ w[3:6]])
        return self.fd - applied

    def step(self, ctx: VerbContext) -> bool:
        self.t_s += ctx.dt_s
        e = self.error(ctx)
        fx, fy, fz = ctx.wrench_n[0:3]
        v_c, w_c = self.comp.velocity(e, math.sqrt(fx * fx + fy * fy + fz * fz))
        why = integrate(ctx, self.rc @ v_c, self.rc @ w_c)
        if why is not None:
            return self.fail(why)
        c = self.command
        if c.settle_s > 0.0:
            inside = all(abs(e[i]) <= c.settle_tol[i] for i in range(6) if self.active[i])
            self.settled_s = self.settled_s + ctx.dt_s if inside else 0.0
            if self.settled_s >= c.settle_s:
                self.settled = True
                ctx.hal.report("fcomply_settled", t_s=round(self.t_s, 4))
                return True
        return bool(self.t_s >= c.duration_s - 1e-9)
