"""Tactile search verbs (paper 3.1): the guarded move and the point of contact.

Guarded move: the tool point moves along a direction d at constant speed; every tick the PC
compares the compensated force against the motion, f = -F . d (the world pushes the tool back),
with the threshold, and it also reads the SP's guard flag (SP_STATUS bit 4, armed through
PC_GUARD_THRESHOLD at threshold + |bias + tool weight| so that the SP's uncompensated magnitude
crossing it implies the compensated force did).  On contact the set-point is put where the
joints were measured, so the servo does not keep pushing the lag it had: the force stays
near F_0.  Reaching the threshold is not an error (unlike the pause threshold).

Point of contact: after the guarded move the PC dwells (settle, then averages force blocks),
steps back by a small displacement, dwells again (F_1), estimates the stiffness
k = (F_0 - F_1) / step_0 and takes steps of F_1 / (k n) so that about n readings are in
contact before it is lost; a least-squares line F = a + b s through the readings in contact
(s = measured tool position along d) crosses zero at s_c = -a / b, the point of contact.  The
position is that of the measured (motor) joints, averaged with the force: a servo at rest can
stand several micrometres off its set-point (Coulomb friction against the integral action),
while the joints and the end-effector are unloaded at the zero crossing, so the motors'
nominal kinematics is the tool's position there.
"""

from __future__ import annotations

import numpy as np

from firmware import commands as cmd
from firmware import dpm_map as dm
from firmware import kinematics as kin
from firmware.forcecontrol import saturate, step_pose
from firmware.forceverbs import Dwell
from firmware.geometry import zero_crossing
from firmware.memory import ContactResult
from firmware.verbs import Verb, VerbContext, register

FORCE_FLOOR_N = 0.3  # a mean reading below this is out of contact (noise about 0.04 N)
LATERAL_V_MAX_M_S = 0.001  # the lateral relaxation of a point of contact moves no faster


def unit(v) -> np.ndarray:
    """v / |v|; ValueError for a zero vector."""
    a = np.asarray(v, dtype=float)
    n = float(np.linalg.norm(a))
    if a.shape != (3,) or n < 1e-9:
        raise ValueError(f"direction {tuple(v)!r} is not a 3-vector of nonzero length")
    return a / n


def shift(ctx: VerbContext, delta: np.ndarray) -> str | None:
    """Move the set-point's tool point by delta (orientation kept) in one tick."""
    x, y, z, yaw, pitch = kin.fk(ctx.q_cmd, ctx.kin)
    return step_pose(ctx, (x + delta[0], y + delta[1], z + delta[2], yaw, pitch))


class GuardedMotion:
    """The guarded move as a part other verbs run: `step` returns None while moving, else
    "contact" or "no_contact" (or a failure reason starting with "!")."""

    def __init__(self, ctx: VerbContext, d: np.ndarray, speed: float, threshold: float,
                 max_distance: float) -> None:
        if not 0.0 < speed <= ctx.cfg.lin_v_max_m_s:
            raise ValueError(f"speed must be in (0, {ctx.cfg.lin_v_max_m_s}] m/s")
        if threshold <= 0.0 or max_distance <= 0.0:
            raise ValueError("threshold_n and max_distance_m must be > 0")
        self.d, self.speed, self.threshold = d, speed, threshold
        self.max_distance = max_distance
        self.travelled = 0.0
        self.v = 0.0
        self.force_n = 0.0
        bg = np.asarray(ctx.force_n[0:3]) - np.asarray(ctx.wrench_n[0:3])
        ctx.set_guard_threshold(threshold + float(np.linalg.norm(bg)))

    def step(self, ctx: VerbContext) -> str | None:
        f = -float(np.dot(ctx.force_base_n[0:3], self.d))
        self.force_n = f
        if f >= self.threshold or ctx.sp_status & dm.STATUS_GUARD:
            self.finish(ctx)
            if step_pose(ctx, kin.fk(ctx.q_meas, ctx.kin)) is not None:
                ctx.q_next = ctx.q_cmd
            return "contact"
        if self.travelled >= self.max_distance:
            self.finish(ctx)
            return "no_contact"
        # Speed ramps with the linear acceleration limit (no jerk into the surface).
        self.v = min(self.speed, self.v + ctx.cfg.lin_a_max_m_s2 * ctx.dt_s)
        ds = min(self.v * ctx.dt_s, self.max_distance - self.travelled)
        self.travelled += ds
        why = shift(ctx, self.d * ds)
        if why is not None:
            self.finish(ctx)
            return "!" + why
        return None

    @staticmethod
    def finish(ctx: VerbContext) -> None:
        ctx.set_guard_threshold(0.0)


@register("guarded_move")
class GuardedMoveVerb(Verb):
    states = ("servo",)
    needs_servo = True

    def start(self, ctx: VerbContext) -> bool:
        c = self.command
        try:
            self.g = GuardedMotion(ctx, unit(c.direction), c.speed_m_s, c.threshold_n,
                                   c.max_distance_m)
        except ValueError as e:
            self.reason = str(e)
            return False
        return True

    def step(self, ctx: VerbContext) -> bool:
        r = self.g.step(ctx)
        if r is None:
            return False
        if r.startswith("!"):
            return self.fail(r[1:])
        ctx.hal.report("guarded_move", contact=r == "contact", force_n=round(self.g.force_n, 3),
                       travelled_m=round(self.g.travelled, 6))
        return True

    def abort(self, ctx: VerbContext) -> None:
        GuardedMotion.finish(ctx)


@register("point_of_contact")
class PointOfContactVerb(Verb):
    """Paper 3.1; the result goes to `ctx.memory.contacts` and a `point_of_contact` report."""

    states = ("servo",)
    needs_servo = True

    def start(self, ctx: VerbContext) -> bool:
        c: cmd.PointOfContact = self.command
        try:
            self.d = unit(c.direction)
            if (c.readings < 3 or c.samples < 1 or c.backoff_m <= 0.0 or c.settle_s < 0.0
                    or c.min_step_m < 0.0 or c.lateral_gain < 0.0):
                raise ValueError("readings >= 3, samples >= 1, backoff_m > 0, min_step_m >= 0, "
                                 "settle_s >= 0, lateral_gain >= 0")
            if c.in_contact:
                self._dwell()
            elif c.tare:
                self.phase, self.part = "tare", Dwell(c.settle_s, 2 * c.samples, tare=True)
            else:
                self._start_guard(ctx)
        except ValueError as e:
            self.reason = str(e)
            return False
        self.readings: list[tuple[float, float]] = []  # (s along d, force against d)
        self.step0 = c.backoff_m
        self.step_m = 0.0
        self.retries = 0
        self.guard_speed = c.speed_m_s
        self.retract_left = 0.0
        return True

    def _start_guard(self, ctx: VerbContext, speed: float | None = None) -> None:
        c = self.command
        self.phase = "guard"
        self.guard_speed = speed or c.speed_m_s
        self.part = GuardedMotion(ctx, self.d, self.guard_speed, c.threshold_n,
                                  c.max_distance_m)

    def _dwell(self) -> None:
        c = self.command
        self.phase, self.part = "dwell", Dwell(c.settle_s, c.samples)

    def step(self, ctx: VerbContext) -> bool:
        c = self.command
        if self.phase == "tare":
            if self.part.step(ctx):
                self._start_guard(ctx)
            return False
        if self.phase == "guard":
            r = self.part.step(ctx)
            if r is None:
                return False
            if r.startswith("!"):
                return self.fail(r[1:])
            if r == "no_contact":
                return self.fail(f"no contact within {c.max_distance_m} m")
            self._dwell()
            return False
        if self.phase == "dwell":
            if c.lateral_gain > 0.0:
                why = self._relax_lateral(ctx)
                if why is not None:
                    return self.fail(why)
            if not self.part.step(ctx):
                return False
            f = -float(np.dot(self.part.mean_force_base[0:3], self.d))
            s = float(np.dot(self.part.mean_tip_m, self.d))
            return self._reading(ctx, s, f)
        if self.phase == "retract":
            ds = min(c.speed_m_s * 2.0 * ctx.dt_s, self.retract_left)
            self.retract_left -= ds
            why = shift(ctx, -self.d * ds)
            if why is not None:
                return self.fail(why)
            return bool(self.retract_left <= 0.0)
        return self.fail(f"bad phase {self.phase}")  # pragma: no cover

    def _relax_lateral(self, ctx: VerbContext) -> str | None:
        """Damping control across d with zero desired force (Figure 2 without the band):
        the set-point moves with the world's lateral push until the tool is unbent."""
        f = np.asarray(ctx.force_base_n[0:3])
        lat = f - float(f @ self.d) * self.d
        v = saturate(self.command.lateral_gain * lat, LATERAL_V_MAX_M_S)
        return shift(ctx, v * ctx.dt_s)

    def _reading(self, ctx: VerbContext, s: float, f: float) -> bool:
        c = self.command
        ctx.hal.report("contact_reading", s_m=round(s, 7), force_n=round(f, 4))
        if f > FORCE_FLOOR_N:
            self.readings.append((s, f))
            if len(self.readings) >= 2 and self.step_m == 0.0:
                (s0, f0), (s1, f1) = self.readings[-2:]
                k = (f0 - f1) / (s0 - s1) if abs(s0 - s1) > 1e-8 else 0.0
                if k <= 0.0:
                    # The step did not show (servo friction held the motors, or noise):
                    # drop this reading and keep moving the set-point away.
                    self.readings.pop(-2)
                    return self._back(ctx, self.step0)
                self.step_m = max(f1 / (k * c.readings), c.min_step_m)
            if len(self.readings) < 3 * c.readings + 2:
                return self._back(ctx, self.step_m or self.step0)
        elif len(self.readings) < 3 and self.retries < 6:
            # Out of contact too early (the guarded stop put the set-point where the lagging
            # joints were, or a step was too large): approach again, slower, smaller steps.
            self.retries += 1
            if self.readings:
                self.step0 /= 2.0
            self._start_guard(ctx, max(self.guard_speed / 8.0, 2e-5))
            return False
        return self._finish(ctx)

    def _back(self, ctx: VerbContext, ds: float) -> bool:
        """Move the set-point ds against d.  Where friction holds the motors the set-point
        keeps moving and they follow in small slips; each reading pairs the force with where
        the joints were measured, so the regression does not depend on how they got there."""
        why = shift(ctx, -self.d * ds)
        if why is not None:
            return self.fail(why)
        self._dwell()
        return False

    def _finish(self, ctx: VerbContext) -> bool:
        c = self.command
        if len(self.readings) < 3:
            return self.fail(f"only {len(self.readings)} readings in contact")
        s = np.array([r[0] for r in self.readings])
        f = np.array([r[1] for r in self.readings])
        try:
            s_c, slope, residual = zero_crossing(s, f)
        except ValueError as e:
            return self.fail(str(e))
        p = self.part.mean_tip_m  # the last reading's position: only its lateral part is used
        centre = p + (s_c - float(np.dot(p, self.d))) * self.d
        point = centre + ctx.cfg.force.probe_radius_m * self.d
        res = ContactResult(tuple(float(v) for v in self.d), tuple(float(v) for v in centre),
                            tuple(float(v) for v in point), len(self.readings),
                            residual, slope)
        ctx.memory.contacts.append(res)
        ctx.hal.report("point_of_contact", direction=list(res.direction),
                       centre_m=list(res.centre_m), point_m=list(res.point_m),
                       points=res.points, residual_n=round(residual, 4),
                       stiffness_n_per_m=round(slope, 1))
        self.phase = "retract"
        self.retract_left = max(0.0, c.retract_m)
        return self.retract_left <= 0.0

    def abort(self, ctx: VerbContext) -> None:
        GuardedMotion.finish(ctx)
