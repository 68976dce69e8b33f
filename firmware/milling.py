"""The `mill` verb: mill a planned cavity with force-controlled velocity (paper section 5).

The operator's `MillCavity` command carries the plan's cavity (CT frame) and the milling
settings, and either a CT -> base transform or none: then the verb mills with the registration
the PC found from the pins (`register`, kept in the PC's memory), as in the procedure.  The
cavity's entry axis (CT z) may lean up to `MAX_ENTRY_TILT_RAD` from the vertical: the burr stays
vertical, and a ball burr cuts the same sphere about its centre whatever its axis, so the
rigidly moved path mills the rigidly moved cavity.  The verb

1. generates the cut path (`firmware.cutpath`) and checks every waypoint is reachable within
   the joint limits, before anything moves;
2. starts the cutter spindle on ACC 3 and holds for `spinup_s`, so the burr is up to speed
   before it enters bone (there is no tachometer: the ACC reports the commanded speed only);
3. runs the path's straight segments one after another, each planned as usual
   (`firmware.trajectory.plan_line`, at rest at both ends), evaluated at the warped time of
   `firmware.timewarp.TimeWarp`: with `fcv` the velocity follows the force, with the gains
   derived for the stiffness along the segment's direction (`segment_gains`); without it the
   warp is off and the plan runs at the constant feed;
4. stops the spindle.

A pause or fault aborts it; the PC stops the spindle then (`PcFirmware._supervise`), and
`abort` stops it as well.  The force is the magnitude of the force vector from the PC's DPM
read minus the reading at the verb's start (tool in free space, same orientation, spindle
stopped), so the tool's weight and the sensor's offset do not count as cutting force.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from firmware import kinematics as kin
from firmware.commands import Command
from firmware.cutpath import Cavity, CtPose, cut_path
from firmware.registration import Registration
from firmware.timewarp import TimeWarp, WarpGains, WarpLimits, derive_gains, stiffness_along
from firmware.trajectory import Trajectory, plan_line
from firmware.verbs import Verb, VerbContext, register


@dataclass(frozen=True)
class MillSettings:
    """How a cavity is milled (the `mill` configuration section; docs/milling.md).

    fcv                       force-controlled velocity (time warp); false: constant feed
    max_force_n               MaxForce of the warp
    tool_stiffness_n_per_m    stiffness at the burr along base x, y, z (burr, sensor, servos
                              and arm in series), as measured in the milling pose: a segment
                              along d is planned for |K d| (`firmware.timewarp.stiffness_along`)
    v_max_m_s                 requested path speed with fcv (limited by `derive_gains`)
    a_max_m_s2                path acceleration and deceleration
    hardest_bone_n_s_per_m    cutting force per feed rate of the hardest bone, burr fully
                              engaged, as the user measured it: sets the constant feed
    feed_margin               constant feed = feed_margin * max_force_n / hardest_bone
    spindle_rpm, spinup_s     cutter speed and the hold that brings it up to speed
    burr_radius_m             radius of the ball burr (the cut path's offset)
    layer_depth_m, stepover_m, clearance_m   the roughing layers (firmware.cutpath)
    finish_allowance_m        stock the roughing leaves on walls and floor (0: no finishing)
    finish_stepover_m         depth between wall contours and step-over of the floor finish
    cavity_size_m             the `mill` scenario's cavity (x, y, depth below the bone top)
    """

    fcv: bool = True
    max_force_n: float = 30.0
    # Measured at the burr in the milling pose (docs/milling.md), rounded up: the stiffest of
    # the static and the dynamic values up to half the force loop's rate, per axis.
    tool_stiffness_n_per_m: tuple[float, float, float] = (5.0e4, 2.5e4, 8.5e5)
    v_max_m_s: float = 0.03
    a_max_m_s2: float = 0.5
    hardest_bone_n_s_per_m: float = 6000.0
    feed_margin: float = 0.8
    spindle_rpm: float = 30000.0
    spinup_s: float = 1.0
    burr_radius_m: float = 0.003
    layer_depth_m: float = 0.002
    stepover_m: float = 0.003  # half the burr: its scallops (0.4 mm) lie in the allowance
    clearance_m: float = 0.004
    finish_allowance_m: float = 0.001
    finish_stepover_m: float = 0.0015  # the largest step leaving scallops <= 0.1 mm (docs)
    cavity_size_m: tuple[float, float, float] = (0.020, 0.014, 0.010)

    def __post_init__(self) -> None:
        positive = ("max_force_n", "v_max_m_s", "a_max_m_s2",
                    "hardest_bone_n_s_per_m", "spindle_rpm", "burr_radius_m",
                    "layer_depth_m", "stepover_m")
        for name in positive:
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name}: must be > 0, got {getattr(self, name)}")
        if not 0.0 < self.feed_margin <= 1.0:
            raise ValueError(f"feed_margin: must be in (0, 1], got {self.feed_margin}")
        if self.spinup_s < 0.0 or self.clearance_m < 0.0 or self.finish_allowance_m < 0.0:
            raise ValueError("spinup_s, clearance_m and finish_allowance_m: must be >= 0")
        if not 0.0 < self.finish_stepover_m <= 2.0 * self.burr_radius_m:
            raise ValueError("finish_stepover_m: must be > 0 and not exceed the burr diameter")
        if self.stepover_m > 2.0 * self.burr_radius_m:
            raise ValueError("stepover_m: must not exceed the burr diameter")
        if len(self.tool_stiffness_n_per_m) != 3 or any(
                not (k > 0.0 and math.isfinite(k)) for k in self.tool_stiffness_n_per_m):
            raise ValueError("tool_stiffness_n_per_m: three positive stiffnesses (x, y, z)")
        if any(not s > 0.0 for s in self.cavity_size_m):
            raise ValueError("cavity_size_m: every extent must be > 0")

    @property
    def constant_feed_m_s(self) -> float:
        """The feed a careful user picks for the hardest bone (paper section 5.0)."""
        return self.feed_margin * self.max_force_n / self.hardest_bone_n_s_per_m


MAX_ENTRY_TILT_RAD = math.radians(15.0)  # the femur may lean this far; the shaft clears the wall


@dataclass(frozen=True)
class MillCavity(Command):
    """Mill `cavity` (CT frame) placed by `ct_pose` (None: the PC's registration from the
    pins), with `settings`; the burr stays vertical (pitch 0) at yaw `yaw_rad`."""

    verb: ClassVar[str] = "mill"
    cavity: Cavity = Cavity((0.0, 0.0, 0.0), (0.01, 0.01, 0.01), 0.003)
    ct_pose: CtPose | None = None
    settings: MillSettings = MillSettings()
    yaw_rad: float = 0.0


def path_of(cavity: Cavity, s: MillSettings) -> tuple[tuple[float, float, float], ...]:
    """The cut path (CT frame) of `cavity` with the settings' burr, layers and finishing."""
    return cut_path(cavity, s.burr_radius_m, s.layer_depth_m, s.stepover_m, s.clearance_m,
                    s.finish_allowance_m, s.finish_stepover_m)


def segment_gains(s: MillSettings, period_s: float,
                  direction: tuple[float, float, float]) -> WarpGains:
    """Path speed, acceleration, R and Q of a straight segment along `direction` (base frame):
    derived for the stiffness along it (the constant feed when fcv is off)."""
    if s.fcv:
        k = stiffness_along(s.tool_stiffness_n_per_m, direction)
        return derive_gains(WarpLimits(s.max_force_n, k, period_s, s.v_max_m_s, s.a_max_m_s2))
    return WarpGains(v_m_s=s.constant_feed_m_s, a_m_s2=s.a_max_m_s2, r_per_n=0.0,
                     q_n_per_s=math.inf, eps=1.0)


@register("mill")
class MillVerb(Verb):
    states = ("servo",)
    needs_servo = True
    moves = True

    def start(self, ctx: VerbContext) -> bool:
        c: MillCavity = self.command
        s = c.settings
        pose = c.ct_pose
        if pose is None:
            reg = ctx.memory.registration
            if not isinstance(reg, Registration):
                self.reason = "no registration: find the pins and register first"
                return False
            pose = CtPose(reg.rotation, reg.translation_m)
        if pose.rotation[2][2] < math.cos(MAX_ENTRY_TILT_RAD):
            self.reason = (f"the cavity's entry axis (CT z) leans more than "
                           f"{math.degrees(MAX_ENTRY_TILT_RAD):.0f} deg from the vertical")
            return False
        try:
            pts = path_of(c.cavity, s)
        except ValueError as e:
            self.reason = str(e)
            return False
        self.poses = [(*pose.apply(p), c.yaw_rad, 0.0) for p in pts]
        q = ctx.q_cmd
        for pose in self.poses:
            try:
                q = kin.ik(pose, ctx.kin, q)
            except kin.IkError as e:
                self.reason = f"unreachable: {e}"
                return False
            for i, (lo, hi) in enumerate(ctx.cfg.joint_limits):
                if not lo <= q[i] <= hi:
                    self.reason = f"joint {i} limit at {pose[:3]}: {q[i]:.4f}"
                    return False
        self.from_pose = kin.fk(ctx.q_cmd, ctx.kin)
        ends = [self.from_pose, *self.poses]
        self.gains = [segment_gains(s, ctx.dt_s, (b[0] - a[0], b[1] - a[1], b[2] - a[2]))
                      for a, b in zip(ends[:-1], ends[1:], strict=True)]
        slow = min(self.gains, key=lambda g: g.v_m_s)
        fast = max(self.gains, key=lambda g: g.v_m_s)
        self.warp = TimeWarp(self.gains[0], s.max_force_n, ctx.dt_s, enabled=s.fcv)
        self.tare = tuple(ctx.force_n[:3])
        self.spin_left_s = s.spinup_s
        self.segment = -1
        self.tau_s = 0.0
        self.traj: Trajectory | None = None
        # The slowest segment's gains (the stiffest direction met) and the fastest's speed.
        ctx.hal.report("mill_plan", waypoints=len(self.poses), v_m_s=slow.v_m_s,
                       a_m_s2=slow.a_m_s2, r_per_n=slow.r_per_n, q_n_per_s=slow.q_n_per_s,
                       v_fastest_m_s=fast.v_m_s, fcv=s.fcv)
        return True

    def _next_segment(self) -> bool:
        """Plan the next straight segment; False when the path is done."""
        self.segment += 1
        if self.segment >= len(self.poses):
            return False
        start = self.from_pose if self.traj is None else self.traj.goal
        g = self.gains[self.segment]
        self.warp.gains = g  # at rest between segments: no velocity step
        self.traj = plan_line(start, self.poses[self.segment], g.v_m_s, g.a_m_s2)
        return True

    def force_n(self, ctx: VerbContext) -> float:
        """Magnitude of the force vector relative to the tare taken at the start."""
        f = ctx.force_n
        t = self.tare
        return math.sqrt((f[0] - t[0]) ** 2 + (f[1] - t[1]) ** 2 + (f[2] - t[2]) ** 2)

    def step(self, ctx: VerbContext) -> bool:
        s: MillSettings = self.command.settings
        ctx.spindle_rpm = s.spindle_rpm
        if self.spin_left_s > 1e-9:
            self.spin_left_s -= ctx.dt_s
            return False
        if self.traj is None:
            self._next_segment()
        self.tau_s += self.warp.step(self.force_n(ctx))
        ctx.hal.probe("mill.force_n", self.warp.force_n)
        ctx.hal.probe("mill.warp_rate", self.warp.rate)
        # A segment ends at rest; the rest of this period's warped time runs on the next one.
        while self.traj is not None and self.tau_s >= self.traj.duration_s:
            self.tau_s -= self.traj.duration_s
            if not self._next_segment():
                ctx.q_next = kin.ik(self.traj.goal, ctx.kin, ctx.q_cmd)
                ctx.spindle_rpm = 0.0
                return True
        try:
            ctx.q_next = kin.ik(self.traj.at(self.tau_s), ctx.kin, ctx.q_cmd)
        except kin.IkError as e:
            ctx.spindle_rpm = 0.0
            return self.fail(f"unreachable: {e}")
        return False

    def abort(self, ctx: VerbContext) -> None:
        ctx.spindle_rpm = 0.0
