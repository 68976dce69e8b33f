"""Verbs of the PC's real-time loop: the verb table and the basic verbs.

A verb is a state machine stepped once per RT tick (paper 1.3: `fcomply` was added "as a new
verb in the real-time loop").  Adding one is a new class decorated with `@register("name")`;
the PC looks verbs up by the command's `verb` name, so nothing else changes.

Per tick the PC first sets `ctx.q_next = ctx.q_cmd` (hold), then calls `step(ctx)` of the
active verb, which may overwrite `ctx.q_next`: the joint set-point for the NEXT tick (the ACCs
reach it at the next SYNC).  `step` returns True when the verb is finished.  Motion verbs keep
their own time value `t_s`, advanced by `ctx.dt_s` per step, and evaluate their trajectory at
it, so a later verb can substitute a warped time (paper 5.1-5.3).
"""

from __future__ import annotations

from typing import Any, ClassVar, Protocol

from firmware import commands as cmd
from firmware import kinematics as kin
from firmware.trajectory import Trajectory, plan_joint, plan_line


class VerbContext(Protocol):
    """What verbs may use of the PC firmware (`firmware.pc.PcFirmware` implements it)."""

    cfg: Any  # PcConfig
    hal: Any
    dt_s: float  # nominal RT period
    q_cmd: tuple[float, ...]  # set-point sent last tick (reached at this tick's SYNC)
    q_next: tuple[float, ...]  # set-point to send this tick
    q_meas: tuple[float, ...]  # positions latched at the last SYNC (ACCn_POSITION)
    servo_on: bool
    spindle_rpm: float
    kin: Any  # kinematics.KinematicParams the PC uses now (calibration replaces it)
    # Force from the DPM, read at the start of this tick (firmware.pc._read_force).
    force_n: tuple[float, ...]  # raw wrench as the SP published it, sensor frame (N, N m)
    force_seq: int | None  # its block sequence number
    force_fresh: bool  # a new good block arrived this tick (False: stale, torn or busy)
    wrench_n: tuple[float, ...]  # bias and tool gravity removed, sensor frame
    force_base_n: tuple[float, ...]  # the same wrench on the base axes
    force_model: Any  # forcemodel.ForceModel in use (identify / tare replace it)
    sp_status: int  # SP_STATUS word (dpm_map.STATUS_*), e.g. the guard bit
    memory: Any  # memory.PcMemory: taught poses and tactile results
    tool_name: str  # the tool the PC believes mounted
    tool_nominal_m: tuple[float, ...]  # that tool's nominal offset (flange frame, from W)

    def power_ok(self) -> bool: ...
    def all_enabled(self) -> bool: ...
    def all_disabled(self) -> bool: ...
    def set_servo(self, on: bool) -> None: ...
    def set_pause_threshold(self, force_n: float, check: bool) -> None: ...
    def clear_pause(self) -> bool: ...
    def fault_reset(self) -> None: ...
    def set_guard_threshold(self, force_n: float) -> None: ...
    def set_force_model(self, model: Any) -> None: ...


class Verb:
    """Base class.  `states`: supervisor states in which the verb may start."""

    name: ClassVar[str] = ""
    states: ClassVar[tuple[str, ...]] = ("idle", "servo")
    needs_servo: ClassVar[bool] = False
    moves: ClassVar[bool] = False  # a force pause aborts it

    def __init__(self, command: cmd.Command) -> None:
        self.command = command
        self.ok = True  # False if it ended without doing its job
        self.reason = ""

    def start(self, ctx: VerbContext) -> bool:
        """Called once before the first step; False rejects the command (set `reason`)."""
        return True

    def step(self, ctx: VerbContext) -> bool:
        """One RT tick; True when done.  A real bool: the PC compiled by mypyc checks it, so
        a comparison that may see a numpy scalar (a scenario's pose) is wrapped in bool()."""
        return True

    def abort(self, ctx: VerbContext) -> None:
        """Stopped by the supervisor (pause, fault); the PC then holds `q_cmd`."""

    def fail(self, reason: str) -> bool:
        self.ok = False
        self.reason = reason
        return True


VERBS: dict[str, type[Verb]] = {}


def register(name: str):
    """Class decorator: put a verb in the table under `name`."""

    def deco(cls: type[Verb]) -> type[Verb]:
        if name in VERBS:
            raise ValueError(f"verb {name!r} registered twice")
        cls.name = name
        VERBS[name] = cls
        return cls

    return deco


def make_verb(command: cmd.Command) -> Verb:
    """The verb object for a command (KeyError if its verb is not registered)."""
    return VERBS[command.verb](command)


@register("hold")
class HoldVerb(Verb):
    states = ("servo",)
    needs_servo = True

    def start(self, ctx: VerbContext) -> bool:
        self.left_s = getattr(self.command, "duration_s", 0.0)
        return True

    def step(self, ctx: VerbContext) -> bool:
        self.left_s -= ctx.dt_s
        return bool(self.left_s <= 1e-9)


@register("wait")
class WaitVerb(Verb):
    def start(self, ctx: VerbContext) -> bool:
        self.left_s = self.command.duration_s
        return True

    def step(self, ctx: VerbContext) -> bool:
        self.left_s -= ctx.dt_s
        return bool(self.left_s <= 1e-9)


@register("servo_on")
class ServoOnVerb(Verb):
    """Waits for power (operator button), enables the amplifiers, waits until they report it."""

    def start(self, ctx: VerbContext) -> bool:
        self.left_s = self.command.timeout_s
        self.enabled = False
        return True

    def step(self, ctx: VerbContext) -> bool:
        self.left_s -= ctx.dt_s
        if self.left_s < 0.0:
            if self.enabled:
                ctx.set_servo(False)
            return self.fail("timeout waiting for power" if not self.enabled
                             else "axes did not report enabled")
        if not self.enabled:
            if ctx.power_ok():
                ctx.set_servo(True)  # the PC starts the set-points at the measured position
                self.enabled = True
            return False
        return ctx.all_enabled()


@register("servo_off")
class ServoOffVerb(Verb):
    states = ("idle", "servo", "paused")

    def start(self, ctx: VerbContext) -> bool:
        ctx.spindle_rpm = 0.0
        ctx.set_servo(False)
        self.left_s = 1.0
        return True

    def step(self, ctx: VerbContext) -> bool:
        self.left_s -= ctx.dt_s
        return ctx.all_disabled() or bool(self.left_s <= 0.0)


@register("spindle")
class SpindleVerb(Verb):
    states = ("servo",)
    needs_servo = True

    def step(self, ctx: VerbContext) -> bool:
        ctx.spindle_rpm = float(self.command.rpm)
        return True


@register("set_pause_threshold")
class SetPauseThresholdVerb(Verb):
    states = ("idle", "servo", "paused")

    def step(self, ctx: VerbContext) -> bool:
        ctx.set_pause_threshold(self.command.force_n, self.command.check_enabled)
        return True


@register("clear_pause")
class ClearPauseVerb(Verb):
    states = ("paused", "servo", "idle")

    def step(self, ctx: VerbContext) -> bool:
        if not ctx.clear_pause():  # guarded: refused while the force is above the threshold
            return self.fail(getattr(ctx, "last_refusal", "refused"))
        return True


@register("fault_reset")
class FaultResetVerb(Verb):
    states = ("fault", "idle", "servo")

    def step(self, ctx: VerbContext) -> bool:
        ctx.fault_reset()
        return True


class _TrajectoryVerb(Verb):
    """Common part of the straight-line verbs: evaluate the plan at the verb's time value."""

    states = ("servo",)
    needs_servo = True
    moves = True
    traj: Trajectory

    def plan(self, ctx: VerbContext) -> Trajectory | None:  # pragma: no cover - abstract
        raise NotImplementedError

    def joints_at(self, ctx: VerbContext, t_s: float, q_ref: tuple[float, ...]
                  ) -> tuple[float, ...]:
        return self.traj.at(t_s)

    def start(self, ctx: VerbContext) -> bool:
        traj = self.plan(ctx)
        if traj is None:
            return False
        self.traj = traj
        self.t_s = 0.0
        # Check the whole path before moving: reachability and joint limits at N points.
        q = ctx.q_cmd
        n = max(2, ctx.cfg.path_check_points)
        for k in range(n + 1):
            try:
                q = self.joints_at(ctx, traj.duration_s * k / n, q)
            except kin.IkError as e:
                self.reason = f"unreachable: {e}"
                return False
            for i, (lo, hi) in enumerate(ctx.cfg.joint_limits):
                if not lo <= q[i] <= hi:
                    self.reason = f"joint {i} limit: {q[i]:.4f} outside [{lo}, {hi}]"
                    return False
        return True

    def step(self, ctx: VerbContext) -> bool:
        self.t_s += ctx.dt_s
        try:
            ctx.q_next = self.joints_at(ctx, self.t_s, ctx.q_cmd)
        except kin.IkError as e:
            return self.fail(f"unreachable: {e}")
        return bool(self.t_s >= self.traj.duration_s)


@register("move_joint")
class MoveJointVerb(_TrajectoryVerb):
    def plan(self, ctx: VerbContext) -> Trajectory | None:
        f = self.command.speed_fraction
        if not 0.0 < f <= 1.0:
            self.reason = "speed_fraction must be in (0, 1]"
            return None
        return plan_joint(ctx.q_cmd, self.command.q, [v * f for v in ctx.cfg.joint_v_max],
                          [a * f for a in ctx.cfg.joint_a_max])


@register("move_linear")
class MoveLinearVerb(_TrajectoryVerb):
    def plan(self, ctx: VerbContext) -> Trajectory | None:
        v = self.command.speed_m_s
        if not 0.0 < v <= ctx.cfg.lin_v_max_m_s:
            self.reason = f"speed must be in (0, {ctx.cfg.lin_v_max_m_s}] m/s"
            return None
        start = kin.fk(ctx.q_cmd, ctx.kin)
        return plan_line(start, self.command.pose, v, ctx.cfg.lin_a_max_m_s2,
                         ctx.cfg.ang_v_max_rad_s, ctx.cfg.ang_a_max_rad_s2)

    def joints_at(self, ctx: VerbContext, t_s: float, q_ref: tuple[float, ...]
                  ) -> tuple[float, ...]:
        return kin.ik(self.traj.at(t_s), ctx.kin, q_ref)
