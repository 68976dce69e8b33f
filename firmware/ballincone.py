"""Ball-in-cone (paper 3.3) and registration verbs.

`ball_in_cone`: normal n from the two taught points (socket centre -> extender end); a guarded
move along -n until the ball touches (1 N), then the seat: fcomply in a constraint frame whose
z is -n, desired force F along it and zero laterally, with one gain and one deadband on all
three axes.  A ball landed on one flank of the cone (a tilted pin, a surgeon's miss) then
slides down it: the velocity is along the force error, which is tangent to the flank in
steady sliding; with a fast lateral and a slow normal gain the ball would lift off the flank
and creep down at the normal axis's pace.  The seat ends when the contact force points along n
(lateral / normal <= `seat_ratio`; on a 45-degree flank it is about 1) for `seat_hold_s`.
Then the lateral check: with the normal force held, a lateral desired force pushes the ball
each way in turn; seated in the cone the ball barely moves, on a flat spot of the head it
slides (friction 0.1 x F is far below the push), so a give above `suspect_m`, or no seat,
marks a suspect seat.  The seat again, and the verb ends holding, with a `confirm_seat` report
(the surgeon's prompt) and the seat remembered for `confirm_seat`.

`confirm_seat`: accepted -> the point of contact backing away along n from the seated
(pressed) position, with the lateral force held at zero (an unbent shaft: the measured tool
point is the ball's): the zero crossing is the ball centre seated without force, the pin's
position in robot coordinates (`memory.pins`, `pin_found`).  Refused -> retract along n.

`register`: the rigid fit of the plan's CT pins to the pins found (firmware.registration).
"""

from __future__ import annotations

import numpy as np

from firmware import commands as cmd
from firmware import kinematics as kin
from firmware.composite import CompositeVerb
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
class BallInConeVerb(CompositeVerb):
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
        self.phase = "approach"
        self.seat_tip = None
        self.seat_f: list[float] = []
        self.held_s = 0.0  # how long the seat test has held (`_seated_now`)
        self.seated = False
        self.seat_time_s = 0.0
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
                seat: bool) -> bool:
        """fcomply in the frame z = -n: `force_n` along z and (fx, fy) laterally.  Seating
        (`seat`): one gain and one deadband on all three axes, so the velocity is along the
        force error and a ball on a flank slides down it (module docstring); the lateral
        check: the check's own gains, which push sideways while barely moving along n."""
        c = self.command
        if seat:
            gains = (c.seat_gain,) * 3
            band = (c.seat_deadband_n,) * 3
        else:
            gains = (c.lateral_gain, c.lateral_gain, c.normal_gain)
            band = (0.1, 0.1, c.normal_deadband_n)
        fc = cmd.FComply(frame=tuple(float(v) for v in self.rc.ravel()),
                         force_n=(fx, fy, c.force_n, 0.0, 0.0, 0.0),
                         gains=(*gains, 0.0, 0.0, 0.0), deadband=(*band, 0.0, 0.0, 0.0),
                         v_max_m_s=0.002, duration_s=duration, settle_s=0.0)
        return self.begin_child(ctx, fc)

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
            if not self._comply(ctx, 0.0, 0.0, c.seat_s, True):
                return self.fail(self.reason)
            return False
        r = self.child.step(ctx)
        if r is None:
            return self.fail(self.child.error)
        if self.phase in ("seat", "resettle"):
            if self._seated_now(ctx):
                self.child.abort(ctx)  # the ball is in the cone: no need to wait for seat_s
                r = True
        if not r:
            return False
        tip = np.asarray(kin.fk(ctx.q_meas, ctx.kin)[0:3])
        if self.phase == "seat":
            # Against the stiff pin the Z axis may hunt (motor friction: stick-slip), so the
            # contact test looks at the whole last second, not at a settled force.
            if max(self.seat_f) < 0.5:
                return self.fail("the ball is not in contact after force control")
            self.seated = self.held_s >= c.seat_hold_s
            self.seat_tip = tip
            self.phase = "wiggle"
        else:
            lateral = (tip - self.seat_tip) - self.n * float((tip - self.seat_tip) @ self.n)
            self.give = max(self.give, float(np.linalg.norm(lateral)))
        if self.wiggles:
            fx, fy = self.wiggles.pop(0)
            if not self._comply(ctx, fx, fy, c.wiggle_s, False):
                return self.fail(self.reason)
            return False
        if self.phase == "wiggle":
            self.phase = "resettle"
            self.held_s = 0.0
            if not self._comply(ctx, 0.0, 0.0, c.seat_s, True):
                return self.fail(self.reason)
            return False
        self.seated = self.seated and self.held_s >= c.seat_hold_s
        suspect = self.give > c.suspect_m or not self.seated
        w = ctx.force_base_n
        lat = np.asarray(w[0:3]) - self.n * float(np.dot(w[0:3], self.n))
        ctx.memory.pending_seat = (tuple(float(v) for v in self.n), suspect,
                                   float(np.linalg.norm(lat)))
        ctx.hal.report("confirm_seat", suspect=suspect, seated=self.seated,
                       seat_time_s=round(self.seat_time_s, 3),
                       give_mm=round(self.give * 1e3, 4),
                       normal=[round(float(v), 5) for v in self.n])
        return True

    def _seated_now(self, ctx: VerbContext) -> bool:
        """Track the seat test on this tick's force; True once it held for `seat_hold_s`.

        The contact force's direction tells a seat from a flank: on one flank of the cone
        (half-angle a, friction angle p) the force on the ball leans a -+ p off n, lateral /
        normal in [tan(a - p), tan(a + p)] (0.82 to 1.22 for the pin's 45 degrees and 0.1);
        in the cone the flanks' lateral parts cancel and the ratio is the controller's small
        residual.  `seat_ratio` lies between (a flat spot also passes: the lateral check
        catches it)."""
        c = self.command
        f = np.asarray(ctx.force_base_n[0:3])
        f_n = float(f @ self.n)  # the pin pushes the ball out of the socket: along +n
        f_lat = float(np.linalg.norm(f - f_n * self.n))
        if self.phase == "seat":
            self.seat_time_s += ctx.dt_s
            # contact along n over the last second (the Z axis may be mid-slip at the end)
            self.seat_f.append(f_n)
            del self.seat_f[:-round(1.0 / ctx.dt_s)]
        ok = f_n >= c.seat_min_n and f_lat <= c.seat_ratio * f_n
        self.held_s = self.held_s + ctx.dt_s if ok else 0.0
        return self.held_s >= c.seat_hold_s

    def abort(self, ctx: VerbContext) -> None:
        GuardedMotion.finish(ctx)
        super().abort(ctx)


@register("confirm_seat")
class ConfirmSeatVerb(CompositeVerb):
    states = ("servo",)
    needs_servo = True

    def start(self, ctx: VerbContext) -> bool:
        seat = ctx.memory.pending_seat
        if seat is None:
            self.reason = "no seat waiting for confirmation"
            return False
        ctx.memory.pending_seat = None
        self.n, self.suspect, self.lateral = np.asarray(seat[0]), seat[1], seat[2]
        c: cmd.ConfirmSeat = self.command
        if c.accept:
            first = cmd.PointOfContact(tuple(float(v) for v in -self.n), in_contact=True,
                                       tare=False, retract_m=c.retract_m,
                                       lateral_gain=c.lateral_gain)
        else:
            ctx.hal.report("seat_refused")
            x, y, z, yaw, pitch = kin.fk(ctx.q_cmd, ctx.kin)
            p = np.array([x, y, z]) + self.n * c.retract_m
            first = cmd.MoveLinear((float(p[0]), float(p[1]), float(p[2]), yaw, pitch), 0.005)
        self.n0 = len(ctx.memory.contacts)
        return self.begin_child(ctx, first)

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
