"""Ball-in-cone (paper 3.3) and registration verbs.

`ball_in_cone`: normal n from the two taught points (socket centre -> extender end); a guarded
move along -n until the ball touches (1 N), then fcomply
in a constraint frame whose z is -n, desired force F along it and zero laterally, until settled.
Then the lateral check: with the same normal force, a lateral desired force pushes the ball
each way in turn; seated in the cone the ball barely moves, on a flat spot of the head it
slides (friction 0.1 x F is far below the push), so a give above `suspect_m` marks a suspect
seat.  The verb ends holding, with a `confirm_seat` report (the surgeon's prompt) and the seat
remembered for `confirm_seat`.

`confirm_seat`: accepted -> the point of contact backing away along n from the seated
(pressed) position: the zero crossing is the ball centre seated without force, the pin's
position in robot coordinates (`memory.pins`, `pin_found`).  Refused -> retract along n.

`register`: the rigid fit of the plan's CT pins to the pins found (firmware.registration).
"""

from __future__ import annotations

import numpy as np

from firmware import commands as cmd
from firmware import kinematics as kin
from firmware.cylinder import ChildRunner
from firmware.memory import PinResult
from firmware.registration import predicted_tre, register_points
from firmware.tactile import GuardedMotion
from firmware.verbs import Verb, VerbContext, register


def frame_with_z(z: np.ndarray) -> np.ndarray:
    """A rotation whose third column is z (unit)."""
    a = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(a, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


@register("ball_in_cone")
class BallInConeVerb(Verb):
    states = ("servo",)
    needs_servo = True

    def start(self, ctx: VerbContext) -> bool:
        c: cmd.BallInCone = self.command
        taught = ctx.memory.taught
        try:
            centre = np.asarray(taught[c.centre_index][0:3])
            top = np.asarray(taught[c.top_index][0:3])
        except IndexError:
            self.reason = "teach the socket centre and the extender end first"
            return False
        n = top - centre
        if np.linalg.norm(n) < 0.005:
            self.reason = "taught points less than 5 mm apart: no normal"
            return False
        self.n = n / np.linalg.norm(n)
        self.rc = frame_with_z(-self.n)
        self.child = ChildRunner()
        self.phase = "approach"
        self.seat_tip = None
        self.seat_f: list[float] = []
        self.give = 0.0
        self.wiggles = [(c.wiggle_n, 0.0), (-c.wiggle_n, 0.0), (0.0, c.wiggle_n),
                        (0.0, -c.wiggle_n)]
        # Into the socket along -n until the ball touches (a guarded move: free-space travel
        # at damping-control speed would take seconds), then force control seats it.
        try:
            self.guard = GuardedMotion(ctx, -self.n, 0.001, 1.0, 0.005)
        except ValueError as e:
            self.reason = str(e)
            return False
        return True

    def _comply(self, ctx: VerbContext, fx: float, fy: float, duration: float,
                settle: float) -> bool:
        c = self.command
        fc = cmd.FComply(frame=tuple(float(v) for v in self.rc.ravel()),
                         force_n=(fx, fy, c.force_n, 0.0, 0.0, 0.0),
                         gains=(c.lateral_gain, c.lateral_gain, c.normal_gain, 0.0, 0.0, 0.0),
                         deadband=(0.1, 0.1, c.normal_deadband_n, 0.0, 0.0, 0.0),
                         v_max_m_s=0.002, duration_s=duration, settle_s=settle,
                         settle_tol=(0.6, 0.6, 1.5 * c.normal_deadband_n, 1.0, 1.0, 1.0))
        if not self.child.begin(ctx, fc):
            self.reason = self.child.error
            return False
        return True

    def step(self, ctx: VerbContext) -> bool:
        c = self.command
        if self.phase == "approach":
            g = self.guard.step(ctx)
            if g is None:
                return False
            if g.startswith("!"):
                return self.fail(g[1:])
            if g == "no_contact":
                return self.fail("nothing within 5 mm below the taught centre")
            self.phase = "seat"
            if not self._comply(ctx, 0.0, 0.0, c.seat_s, 0.0):
                return self.fail(self.reason)
            return False
        r = self.child.step(ctx)
        if r is None:
            return self.fail(self.child.error)
        if self.phase == "seat":
            # contact force along n over the last second (the Z axis may be mid-slip at the end)
            self.seat_f.append(float(np.dot(ctx.force_base_n[0:3], self.n)))
            del self.seat_f[:-round(1.0 / ctx.dt_s)]
        if not r:
            return False
        tip = np.asarray(kin.fk(ctx.q_meas, ctx.kin)[0:3])
        if self.phase == "seat":
            # Against the stiff pin the Z axis may hunt (motor friction: stick-slip), so the
            # test is contact at the end, not a settled force; the wiggle judges the seat.
            if max(self.seat_f) < 0.5:
                return self.fail("the ball is not in contact after force control")
            self.seat_tip = tip
            self.phase = "wiggle"
        else:
            lateral = (tip - self.seat_tip) - self.n * float((tip - self.seat_tip) @ self.n)
            self.give = max(self.give, float(np.linalg.norm(lateral)))
        if self.wiggles:
            fx, fy = self.wiggles.pop(0)
            if not self._comply(ctx, fx, fy, c.wiggle_s, 0.0):
                return self.fail(self.reason)
            return False
        if self.phase == "wiggle":
            self.phase = "resettle"
            if not self._comply(ctx, 0.0, 0.0, c.seat_s / 2.0, 0.0):
                return self.fail(self.reason)
            return False
        suspect = self.give > c.suspect_m
        w = ctx.force_base_n
        lat = np.asarray(w[0:3]) - self.n * float(np.dot(w[0:3], self.n))
        ctx.memory.pending_seat = (tuple(float(v) for v in self.n), suspect,
                                   float(np.linalg.norm(lat)))
        ctx.hal.report("confirm_seat", suspect=suspect, give_mm=round(self.give * 1e3, 4),
                       normal=[round(float(v), 5) for v in self.n])
        return True

    def abort(self, ctx: VerbContext) -> None:
        GuardedMotion.finish(ctx)
        self.child.abort(ctx)


@register("confirm_seat")
class ConfirmSeatVerb(Verb):
    states = ("servo",)
    needs_servo = True

    def start(self, ctx: VerbContext) -> bool:
        seat = ctx.memory.pending_seat
        if seat is None:
            self.reason = "no seat waiting for confirmation"
            return False
        ctx.memory.pending_seat = None
        self.n, self.suspect, self.lateral = np.asarray(seat[0]), seat[1], seat[2]
        self.child = ChildRunner()
        c: cmd.ConfirmSeat = self.command
        if c.accept:
            first = cmd.PointOfContact(tuple(float(v) for v in -self.n), in_contact=True,
                                       tare=False, retract_m=c.retract_m)
        else:
            ctx.hal.report("seat_refused")
            x, y, z, yaw, pitch = kin.fk(ctx.q_cmd, ctx.kin)
            p = np.array([x, y, z]) + self.n * c.retract_m
            first = cmd.MoveLinear((float(p[0]), float(p[1]), float(p[2]), yaw, pitch), 0.005)
        self.n0 = len(ctx.memory.contacts)
        if not self.child.begin(ctx, first):
            self.reason = self.child.error
            return False
        return True

    def step(self, ctx: VerbContext) -> bool:
        r = self.child.step(ctx)
        if r is None:
            return self.fail(self.child.error)
        if not r:
            return False
        if self.command.accept:
            found = ctx.memory.contacts[-1]
            pin = PinResult(found.centre_m, tuple(float(v) for v in self.n), self.suspect,
                            self.lateral)
            ctx.memory.pins.append(pin)
            ctx.hal.report("pin_found", index=len(ctx.memory.pins) - 1,
                           centre_m=list(pin.centre_m), suspect=pin.suspect)
        return True

    def abort(self, ctx: VerbContext) -> None:
        self.child.abort(ctx)


@register("register")
class RegisterVerb(Verb):
    states = ("servo", "idle")

    def step(self, ctx: VerbContext) -> bool:
        c: cmd.Register = self.command
        n = len(c.pins_ct_m)
        found = ctx.memory.pins[-n:] if n else []
        if n < 3 or len(found) < n:
            return self.fail(f"need {max(n, 3)} pins found, have {len(found)}")
        if any(p.suspect for p in found):
            return self.fail("a suspect seat is not a pin: find it again")
        try:
            reg = register_points(c.pins_ct_m, [p.centre_m for p in found])
        except ValueError as e:
            return self.fail(str(e))
        tre = predicted_tre(c.pins_ct_m, c.target_ct_m, reg.fle_m)
        ctx.memory.registration = reg
        ctx.hal.report("registered", ct_to_base=reg.matrix(), fre_mm=reg.fre_m * 1e3,
                       predicted_tre_mm=tre * 1e3)
        return True
