"""Verbs of the force path: dwell-and-average (a part other verbs use), tare, tool
identification (firmware.forcemodel) and the pendant's teach button."""

from __future__ import annotations

import numpy as np

from firmware import kinematics as kin
from firmware.forcemodel import IdentificationError, identify, tare
from firmware.trajectory import plan_joint
from firmware.verbs import Verb, VerbContext, register


class Dwell:
    """Hold for `settle_s`, then average `samples` fresh force blocks (stale ticks are not
    counted).  `tare=True` re-estimates the bias from the raw mean at the end."""

    def __init__(self, settle_s: float, samples: int, tare: bool = False) -> None:
        self.left_s = settle_s
        self.samples = samples
        self.tare = tare
        self.raw: list[tuple[float, ...]] = []
        self.base: list[tuple[float, ...]] = []
        self.tips: list[tuple[float, ...]] = []
        self.mean_raw = np.zeros(6)
        self.mean_force_base = np.zeros(6)
        self.mean_tip_m = np.zeros(3)  # tool point of the measured joints (nominal kinematics)

    def step(self, ctx: VerbContext) -> bool:
        """One tick; True once the average is taken."""
        if self.left_s > 1e-9:
            self.left_s -= ctx.dt_s
            return False
        if ctx.force_fresh:
            self.raw.append(ctx.force_n)
            self.base.append(ctx.force_base_n)
            self.tips.append(kin.fk(ctx.q_meas, ctx.kin)[0:3])
        if len(self.raw) < self.samples:
            return False
        self.mean_raw = np.mean(np.asarray(self.raw), axis=0)
        self.mean_force_base = np.mean(np.asarray(self.base), axis=0)
        self.mean_tip_m = np.mean(np.asarray(self.tips), axis=0)
        if self.tare:
            r = kin.fk_rotation(ctx.q_meas, ctx.kin)
            ctx.set_force_model(tare(ctx.force_model, r, self.mean_raw))
            ctx.hal.report("tare", bias=[round(float(b), 4) for b in ctx.force_model.bias])
        return True


@register("tare")
class TareVerb(Verb):
    states = ("servo", "idle")

    def start(self, ctx: VerbContext) -> bool:
        if self.command.samples < 1:
            self.reason = "samples >= 1"
            return False
        self.dwell = Dwell(0.0, self.command.samples, tare=True)
        return True

    def step(self, ctx: VerbContext) -> bool:
        return self.dwell.step(ctx)


@register("teach")
class TeachVerb(Verb):
    """The teach button: the measured pose (nominal kinematics) joins `memory.taught`."""

    states = ("servo", "idle")

    def step(self, ctx: VerbContext) -> bool:
        pose = tuple(float(v) for v in kin.fk(ctx.q_meas, ctx.kin))
        ctx.memory.taught.append(pose)
        ctx.hal.report("taught", index=len(ctx.memory.taught) - 1,
                       pose=[round(v, 6) for v in pose])
        return True


@register("identify_tool")
class IdentifyToolVerb(Verb):
    """Visit each pitch, dwell and average, fit bias + mass + centre of mass, go back."""

    states = ("servo",)
    needs_servo = True
    moves = True

    def start(self, ctx: VerbContext) -> bool:
        c = self.command
        lo, hi = ctx.cfg.joint_limits[4]
        if len(set(c.pitches_rad)) < 3 or not all(lo <= p <= hi for p in c.pitches_rad):
            self.reason = f"need >= 3 distinct pitches inside [{lo}, {hi}] rad"
            return False
        if c.samples < 1 or c.settle_s < 0.0:
            self.reason = "samples >= 1 and settle_s >= 0"
            return False
        self.q0 = ctx.q_cmd
        self.targets = [(*self.q0[0:4], p) for p in c.pitches_rad] + [self.q0]
        self.rotations: list[np.ndarray] = []
        self.wrenches: list[np.ndarray] = []
        self._next_move(ctx)
        return True

    def _next_move(self, ctx: VerbContext) -> None:
        goal = self.targets.pop(0)
        f = 0.3  # a slow, smooth swing: the tool must be at rest when measured
        self.traj = plan_joint(ctx.q_cmd, goal, [v * f for v in ctx.cfg.joint_v_max],
                               [a * f for a in ctx.cfg.joint_a_max])
        self.t_s = 0.0
        self.dwell: Dwell | None = None

    def step(self, ctx: VerbContext) -> bool:
        if self.dwell is None:
            self.t_s += ctx.dt_s
            ctx.q_next = self.traj.at(self.t_s)
            if self.t_s < self.traj.duration_s:
                return False
            if not self.targets:  # back at the start: fit
                return self._fit(ctx)
            self.dwell = Dwell(self.command.settle_s, self.command.samples)
            return False
        if not self.dwell.step(ctx):
            return False
        self.rotations.append(kin.fk_rotation(ctx.q_meas, ctx.kin))
        self.wrenches.append(self.dwell.mean_raw)
        self._next_move(ctx)
        return False

    def _fit(self, ctx: VerbContext) -> bool:
        try:
            model = identify(self.rotations, self.wrenches, ctx.cfg.force.gravity_mps2)
        except IdentificationError as e:
            self.ok, self.reason = False, str(e)
            return True
        ctx.set_force_model(model)
        ctx.hal.report("tool_identified", mass_kg=round(model.mass_kg, 5),
                       com_m=[round(v, 5) for v in model.com_m],
                       bias=[round(v, 4) for v in model.bias],
                       residual_n=round(model.residual_n, 4))
        return True
