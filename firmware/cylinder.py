"""Top centre of a cylinder (paper 3.2) as a verb made of other verbs.

Three points of contact on the top face (searching down, at `top_fraction` of the radius from
the guessed centre, 120 degrees apart) give the plane of the ball centres; three on the edge
(searching towards the axis, `depth_m` below the top) projected onto that plane give a circle
(radius = cylinder + ball) whose centre is the top centre's ball-centre position.  The moves in
between go up to `hover_m` above the top, across, and down, so the ball never drags on the
post.  The children are ordinary commands run by the same verb table, one after the other.
"""

from __future__ import annotations

import math

import numpy as np

from firmware import commands as cmd
from firmware import kinematics as kin
from firmware.composite import CompositeVerb
from firmware.geometry import circle_centre, plane
from firmware.memory import CentreResult
from firmware.verbs import VerbContext, register


@register("cylinder_centre")
class CylinderCentreVerb(CompositeVerb):
    states = ("servo",)
    needs_servo = True

    def start(self, ctx: VerbContext) -> bool:
        c: cmd.CylinderCentre = self.command
        if c.radius_m <= 0.0 or not 0.0 <= c.top_fraction < 1.0 or c.depth_m <= 0.0:
            self.reason = "radius_m > 0, 0 <= top_fraction < 1, depth_m > 0"
            return False
        self.n0 = len(ctx.memory.contacts)
        self.plan = self._top_plan()
        self.edge_planned = False
        return self._next(ctx)

    def _pose(self, p) -> tuple[float, ...]:
        c = self.command
        return (float(p[0]), float(p[1]), float(p[2]), c.yaw_rad, c.pitch_rad)

    def _visit(self, start: np.ndarray, d: np.ndarray, hover_z: float) -> list[cmd.Command]:
        c = self.command
        v = c.move_speed_m_s
        return [cmd.MoveLinear(self._pose((start[0], start[1], hover_z)), v),
                cmd.MoveLinear(self._pose(start), v),
                cmd.PointOfContact(tuple(float(x) for x in d), retract_m=c.clearance_m),
                cmd.MoveLinear(self._pose((start[0], start[1], hover_z)), v)]

    def _top_plan(self) -> list[cmd.Command]:
        c = self.command
        g = np.asarray(c.centre_m, dtype=float)
        hover = g[2] + c.hover_m
        out: list[cmd.Command] = []
        for k in range(3):
            a = c.first_azimuth_rad + 2.0 * math.pi * k / 3.0
            p = g + np.array([math.cos(a), math.sin(a), 0.0]) * c.radius_m * c.top_fraction
            out += self._visit(p + np.array([0.0, 0.0, c.clearance_m]),
                               np.array([0.0, 0.0, -1.0]), hover)
        return out

    def _edge_plan(self, ctx: VerbContext) -> list[cmd.Command]:
        c = self.command
        tops = [r.centre_m for r in ctx.memory.contacts[self.n0:self.n0 + 3]]
        z_top = float(np.mean([t[2] for t in tops]))  # ball centre on the top face
        g = np.asarray(c.centre_m, dtype=float)
        r = ctx.cfg.force.probe_radius_m
        out: list[cmd.Command] = []
        for k in range(3):
            a = c.first_azimuth_rad + math.pi / 3.0 + 2.0 * math.pi * k / 3.0
            e = np.array([math.cos(a), math.sin(a), 0.0])
            start = g + e * (c.radius_m + r + c.clearance_m)
            start[2] = z_top - r - c.depth_m
            out += self._visit(start, -e, z_top + c.hover_m)
        return out

    def _next(self, ctx: VerbContext) -> bool:
        if not self.plan and not self.edge_planned:
            self.edge_planned = True
            self.plan = self._edge_plan(ctx)
        if not self.plan:
            return False
        return self.begin_child(ctx, self.plan.pop(0))

    def step(self, ctx: VerbContext) -> bool:
        r = self.child.step(ctx)
        if r is None:
            return self.fail(self.child.error)
        if not r:
            return False
        if self.plan or not self.edge_planned:
            if not self._next(ctx):
                return self.fail(self.reason)
            return False
        return self._fit(ctx)

    def _fit(self, ctx: VerbContext) -> bool:
        found = ctx.memory.contacts[self.n0:]
        if len(found) != 6:
            return self.fail(f"{len(found)} of 6 points of contact")
        top = np.array([f.centre_m for f in found[:3]])
        edge = np.array([f.centre_m for f in found[3:]])
        origin, n = plane(top)
        centre, radius = circle_centre(edge, origin, n)
        centre = centre + n * float((origin - centre) @ n)  # on the plane of the top points
        pose = kin.fk(ctx.q_cmd, ctx.kin)
        res = CentreResult(tuple(float(v) for v in centre), tuple(float(v) for v in n),
                           radius, tuple(float(v) for v in pose))
        ctx.memory.centres.append(res)
        ctx.hal.report("cylinder_centre", centre_m=list(res.centre_m), normal=list(res.normal),
                       radius_m=round(radius, 7), yaw_rad=round(pose[3], 6),
                       pitch_rad=round(pose[4], 6))
        return True
