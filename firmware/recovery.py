"""The PC's recovery after a force pause (paper section 2.0), as a state machine of verbs.

On a pause (the SP's flag in the DPM) the PC's supervisor calls `Recovery.on_pause`: the
interrupted motion is kept (`Interrupted`: the verb object with its path parameter `t_s`,
its command, the joint set-point and tool pose at the interruption, the cutter speed), the
cutter is turned off, set-points freeze, and the automatic back-off starts:

`BackOffVerb` ("back_off", started by the PC itself)
    1. writes the pause check off and waits until the SP's status says it is off;
    2. moves the tool point slowly along the measured force, i.e. opposite to the force the
       tool applies (the sensor reads the external load on the tool, in the flange frame:
       along it is away from what the tool pushes on), until the force is below
       `release_fraction` of the pause threshold, at most `backoff_max_m`.  The SP's stop
       threshold stays armed: it is the SP's own and the PC cannot switch it off, so a
       back-off that raises the force instead trips the relay;
    3. re-enables the pause check and clears the pause flag (the SP sees the force below
       the threshold), then the PC waits in 'paused' for the operator.

`Recover(kind)` on the pendant ("recover"), the paper's three kinds:
    1. the problem was corrected where the robot stands: return to the interruption point
       (undoing the back-off) and continue the interrupted motion;
    2. the operator cleared the pause and moved the robot away (any motion command), then
       corrected: return to the interruption point and resume from there (same mechanism as
       1, from wherever the robot now is);
    3. moved away and corrected: continue to the interrupted motion's destination from the
       current position (the command re-planned from here).
Resuming restores the cutter speed (with `spinup_s` to reach it) and ramps the interrupted
verb's time rate from 0 to 1 over `resume_ramp_s`, so the path continues without a
velocity step.  A verb without a path parameter `t_s` (the `mill` verb keeps its own
progress) resumes from its frozen set-point, stepping on from its own state, without the
ramp.  A pause during the recovery keeps the original interruption (or, once the
interrupted verb is running again, the new point on it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar, Protocol

from firmware import commands as cmd
from firmware import dpm_map as dm
from firmware import kinematics as kin
from firmware.trajectory import plan_line
from firmware.verbs import VERBS, Verb, VerbContext, register

KINDS = (1, 2, 3)


@dataclass(frozen=True)
class RecoveryConfig:
    """Back-off and resume settings of the PC."""

    backoff_speed_m_s: float = 0.005
    backoff_max_m: float = 0.010  # a small motion: beyond this the back-off gives up
    release_fraction: float = 0.5  # back off until |F| < this x the pause threshold
    handshake_ticks: int = 10  # RT ticks to wait for the SP to confirm the check state
    return_speed_m_s: float = 0.01  # move back to the interruption point
    resume_ramp_s: float = 0.3  # time-rate ramp of the resumed verb
    spinup_s: float = 0.5  # cutter spin-up before cutting resumes

    def __post_init__(self) -> None:
        # Each message starts with the field's name (the configuration prefixes its section).
        for name in ("backoff_speed_m_s", "backoff_max_m", "return_speed_m_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}: must be > 0")
        if not 0.0 < self.release_fraction < 1.0:
            raise ValueError("release_fraction: must be in (0, 1)")
        if self.handshake_ticks < 1:
            raise ValueError("handshake_ticks: must be >= 1")
        for name in ("resume_ramp_s", "spinup_s"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name}: must be >= 0")


@dataclass(frozen=True)
class Recover(cmd.Command):
    """Operator's choice of recovery after a force pause (paper 2.0): 1 continue, 2 return to
    the interruption point and resume, 3 continue to the destination from here."""

    verb: ClassVar[str] = "recover"
    kind: int = 1


@dataclass(frozen=True)
class Interrupted:
    """The motion a pause interrupted."""

    verb: Verb
    command: cmd.Command
    t_s: float | None  # the verb's path parameter at the interruption (None: it has none)
    q: tuple[float, ...]  # joint set-point at the interruption
    pose: tuple[float, ...]  # tool pose (x, y, z, yaw, pitch) of q, nominal model
    spindle_rpm: float


class RecoveryContext(VerbContext, Protocol):
    """What the recovery verbs use of the PC firmware besides `VerbContext`."""

    state: str
    verb: Verb | None
    recovery: Recovery
    force_n: tuple[float, ...]  # last force block from the DPM (sensor frame, N and N m)
    force_mag_n: float
    stale_ticks: int  # RT ticks since the last new force block
    sp_status: int  # SP_STATUS word as last read from the DPM
    pause_threshold_n: float
    last_refusal: str

    def clear_pause(self, keep_state: bool = False) -> bool: ...


class Recovery:
    """Holds the interrupted motion between a pause and the operator's recovery.

    The record is replaced only by a pause of a motion verb while none is pending; an
    operator's own move during a recovery (kind 2 or 3) that is paused is discarded, so the
    original interruption is not lost; a pause of the resumed motion moves the record to
    the new point on it.
    """

    def __init__(self, cfg: RecoveryConfig) -> None:
        self.cfg = cfg
        self.interrupted: Interrupted | None = None

    def on_pause(self, ctx: RecoveryContext) -> None:
        """Called by the supervisor in the RT tick that sees the pause flag: keep the motion,
        freeze the set-points, cutter off, start the automatic back-off."""
        v = ctx.verb
        keep = self.interrupted
        if isinstance(v, RecoverVerb):
            v = v.inner  # None while returning: the original interruption stays
        elif keep is not None and v is not None:
            v.abort(ctx)  # the operator's own move during a recovery
            ctx.hal.report("verb_abort", verb=v.name)
            v = None
        if v is not None and v.moves:
            q, t_s = _where_interrupted(ctx, v)
            try:
                pose = kin.fk(q, ctx.cfg.kin)
            except (ValueError, OverflowError):
                pose = (math.nan,) * 5
            keep = Interrupted(v, v.command, t_s, q, pose,
                               ctx.spindle_rpm if ctx.spindle_rpm else self._rpm(keep))
        self.interrupted = keep
        ctx.verb = None
        ctx.q_next = ctx.q_cmd
        ctx.spindle_rpm = 0.0
        if keep is not None:
            ctx.hal.report("motion_interrupted", verb=keep.verb.name, t_s=keep.t_s,
                           pose=[round(p, 6) for p in keep.pose])
        back = BackOffVerb(cmd.Command())
        if back.start(ctx):
            ctx.verb = back
            ctx.hal.report("verb_start", verb=back.name, command="automatic")
        else:
            ctx.hal.report("backoff_skipped", reason=back.reason)

    def on_abort(self, ctx: RecoveryContext) -> None:
        """A fault or a power loss aborts the active verb: a motion verb is recorded (if no
        record is pending) so that the operator can recover it once power is back."""
        v = ctx.verb
        if isinstance(v, RecoverVerb):
            v = v.inner
        if v is None or not v.moves or isinstance(v, BackOffVerb) or (
                self.interrupted is not None and ctx.verb is not v):
            return
        q, t_s = _where_interrupted(ctx, v)
        try:
            pose = kin.fk(q, ctx.cfg.kin)
        except (ValueError, OverflowError):
            return
        self.interrupted = Interrupted(v, v.command, t_s, q, pose, ctx.spindle_rpm)
        ctx.hal.report("motion_interrupted", verb=v.name, t_s=t_s,
                       pose=[round(p, 6) for p in pose])

    @staticmethod
    def _rpm(keep: Interrupted | None) -> float:
        return keep.spindle_rpm if keep is not None else 0.0


def _where_interrupted(ctx: RecoveryContext, v: Verb) -> tuple[tuple[float, ...], float | None]:
    """The interruption point (joints, on the verb's path) and the path parameter there.

    The point is the path's point nearest where the tool was measured (the positions
    latched at the previous SYNC, the newest the PC has), not the last set-point: a tool
    stopped by an obstacle lags its set-point by the servo's following error (millimetres
    against a soft retractor), and resuming from the set-point would skip that part of the
    path.  The path is searched backwards from the set-point at a tenth of the RT period."""
    t_s = getattr(v, "t_s", None)
    q = ctx.q_meas
    if t_s is None or not hasattr(v, "joints_at"):
        return ctx.q_cmd, t_s
    try:
        p = kin.fk(q, ctx.cfg.kin)
        best, best_d, t, q_ref = t_s, math.inf, t_s, ctx.q_cmd
        step = ctx.dt_s / 10
        while t >= 0.0:
            qt = v.joints_at(ctx, t, q_ref)
            pt = kin.fk(qt, ctx.cfg.kin)
            d = (pt[0] - p[0]) ** 2 + (pt[1] - p[1]) ** 2 + (pt[2] - p[2]) ** 2
            if d > 2.0 * best_d + 1e-10:
                break  # past the nearest point, moving away again
            if d < best_d:
                best, best_d = t, d
            q_ref = qt
            t -= step
        return v.joints_at(ctx, best, ctx.q_cmd), best
    except kin.IkError:
        return ctx.q_cmd, t_s


@register("back_off")
class BackOffVerb(Verb):
    """Automatic back-off after a pause (started by `Recovery.on_pause`, not by the pendant)."""

    states = ("paused",)
    needs_servo = True

    def start(self, ctx: RecoveryContext) -> bool:
        rc = ctx.cfg.recovery
        self.phase = "check_off"
        self.wait = rc.handshake_ticks
        self.threshold_n = ctx.pause_threshold_n
        f = ctx.force_n
        r = kin.fk_rotation(ctx.q_cmd, ctx.cfg.kin)
        # Reading = external load on the tool, sensor axes = flange axes (nominal model): the
        # load in the base frame points away from the contact.  (The tool's weight is in it
        # too; small beside a force that passed the pause threshold.)
        d = [r[i][0] * f[0] + r[i][1] * f[1] + r[i][2] * f[2] for i in range(3)]
        n = math.sqrt(d[0] ** 2 + d[1] ** 2 + d[2] ** 2)
        if n < 1e-6:
            self.reason = "no measured force to back off from"
            return False
        self.dir = (d[0] / n, d[1] / n, d[2] / n)
        self.start_pose = kin.fk(ctx.q_cmd, ctx.cfg.kin)
        self.dist_m = 0.0
        ctx.set_pause_threshold(self.threshold_n, False)
        return True

    def step(self, ctx: RecoveryContext) -> bool:
        rc = ctx.cfg.recovery
        checking = bool(ctx.sp_status & dm.STATUS_PAUSE_CHECK)
        if self.phase == "check_off":
            if checking:
                self.wait -= 1
                if self.wait < 0:
                    return self._end(ctx, "the SP did not confirm the pause check off")
                return False
            self.phase = "move"
        if self.phase == "move":
            if ctx.force_mag_n < rc.release_fraction * self.threshold_n and ctx.stale_ticks == 0:
                ctx.hal.report("backoff_done", distance_m=self.dist_m, force_n=ctx.force_mag_n)
                return self._end(ctx, "")
            if self.dist_m >= rc.backoff_max_m:
                return self._end(ctx, f"force {ctx.force_mag_n:.1f} N after "
                                      f"{self.dist_m * 1e3:.1f} mm")
            self.dist_m = min(rc.backoff_max_m, self.dist_m + rc.backoff_speed_m_s * ctx.dt_s)
            p = self.start_pose
            pose = (p[0] + self.dir[0] * self.dist_m, p[1] + self.dir[1] * self.dist_m,
                    p[2] + self.dir[2] * self.dist_m, p[3], p[4])
            try:
                ctx.q_next = kin.ik(pose, ctx.cfg.kin, ctx.q_cmd)
            except kin.IkError as e:
                return self._end(ctx, f"unreachable: {e}")
            return False
        # phase "check_on": wait for the SP to confirm the check is back on
        if checking:
            return True
        self.wait -= 1
        if self.wait < 0:
            return self.fail("the SP did not confirm the pause check on")
        return False

    def abort(self, ctx: RecoveryContext) -> None:
        """Stopped by the supervisor (power lost, fault): the pause check must not stay off."""
        if self.phase in ("check_off", "move"):
            ctx.set_pause_threshold(self.threshold_n, True)

    def _end(self, ctx: RecoveryContext, failure: str) -> bool:
        """Pause check back on (paper: before the user's recovery), pause flag cleared."""
        ctx.set_pause_threshold(self.threshold_n, True)
        if failure:
            ctx.hal.report("backoff_failed", reason=failure)
            self.ok = False
            self.reason = failure
            return True
        ctx.clear_pause(keep_state=True)
        self.phase = "check_on"
        self.wait = ctx.cfg.recovery.handshake_ticks
        return False


@register("recover")
class RecoverVerb(Verb):
    """The operator's recovery kind 1, 2 or 3 (see the module docstring)."""

    states = ("paused", "servo")
    needs_servo = True
    moves = True

    def start(self, ctx: RecoveryContext) -> bool:
        kind = self.command.kind
        it = ctx.recovery.interrupted
        if kind not in KINDS:
            self.reason = f"recovery kind must be one of {KINDS}, got {kind!r}"
            return False
        if it is None:
            self.reason = "no interrupted motion to recover"
            return False
        if ((ctx.state == "paused" or ctx.sp_status & dm.STATUS_PAUSE)
                and not ctx.clear_pause()):
            self.reason = "pause not cleared: " + ctx.last_refusal
            return False
        self.inner: Verb | None = None
        self.it = it
        self.kind = kind
        if kind == 3:
            v = VERBS[it.command.verb](it.command)
            if not v.start(ctx):
                self.reason = f"re-plan to the destination: {v.reason}"
                return False
            self._begin_resume(ctx, v)
            return True
        start = kin.fk(ctx.q_cmd, ctx.cfg.kin)
        rc = ctx.cfg.recovery
        self.ret = plan_line(start, it.pose, rc.return_speed_m_s, ctx.cfg.lin_a_max_m_s2,
                             ctx.cfg.ang_v_max_rad_s, ctx.cfg.ang_a_max_rad_s2)
        self.t_s = 0.0
        self.phase = "return"
        return True

    def _begin_resume(self, ctx: RecoveryContext, v: Verb) -> None:
        self.inner = v
        self.spin_left_s = ctx.cfg.recovery.spinup_s if self.it.spindle_rpm else 0.0
        ctx.spindle_rpm = self.it.spindle_rpm
        self.rate = 0.0
        self.phase = "spinup"
        ctx.hal.report("recovery_resume", recovery=self.kind, verb=v.name,
                       t_s=getattr(v, "t_s", None))

    def step(self, ctx: RecoveryContext) -> bool:
        if self.phase == "return":
            self.t_s += ctx.dt_s
            try:
                ctx.q_next = kin.ik(self.ret.at(self.t_s), ctx.cfg.kin, ctx.q_cmd)
            except kin.IkError as e:
                return self.fail(f"unreachable: {e}")
            if self.t_s >= self.ret.duration_s:
                ctx.q_next = self.it.q  # exactly the interrupted set-point
                if self.it.t_s is not None:
                    self.it.verb.t_s = self.it.t_s
                self._begin_resume(ctx, self.it.verb)
            return False
        if self.phase == "spinup":
            self.spin_left_s -= ctx.dt_s
            if self.spin_left_s > 1e-9:
                return False
            self.phase = "resume"
        v = self.inner
        ramp = ctx.cfg.recovery.resume_ramp_s
        if hasattr(v, "t_s") and self.rate < 1.0:
            self.rate = min(1.0, self.rate + ctx.dt_s / ramp) if ramp > 0 else 1.0
            v.t_s -= ctx.dt_s * (1.0 - self.rate)  # the verb adds dt: net advance rate * dt
        done = v.step(ctx)
        if done:
            if not v.ok:
                return self.fail(v.reason)
            ctx.recovery.interrupted = None
            ctx.hal.report("recovery_done", recovery=self.kind, verb=v.name)
        return done

    def abort(self, ctx: RecoveryContext) -> None:
        if self.inner is not None:
            self.inner.abort(ctx)
