"""Tool change on the PC: the kinematics follow the tool the operator mounts.

The PC knows each tool by its nominal offset (flange frame, from the wrist centre W, as in
`firmware.kinematics.KinematicParams.tool_offset_m`), which the operator's `ChangeTool`
command carries.  End-effector calibration (pivot fit) corrects the offset of the tool mounted
at the time: its correction e = calibrated - nominal is an error of the tool mount and flange,
shared by every tool seated in the same holder.  A tool change therefore keeps e:

    t_new = nominal_new + (t_now - nominal_now)

Without a calibration e is zero and the PC uses the new tool's nominal offset.  The verb does
not move the arm; the mill verb tares the force sensor at its own start, so the new tool's
weight is not taken for cutting force.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import ClassVar

from firmware.commands import Command
from firmware.verbs import Verb, VerbContext, register

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class ChangeTool(Command):
    """The operator has mounted tool `name`, whose nominal offset is `nominal_offset_m`."""

    verb: ClassVar[str] = "change_tool"
    name: str = "cutter"
    nominal_offset_m: Vec3 = (0.0, 0.0, 0.28)


def changed_offset(now_m: Vec3, nominal_now_m: Vec3, nominal_new_m: Vec3) -> Vec3:
    """The new tool's offset keeping the calibration's correction of the current one."""
    return tuple(float(n + (a - b)) for n, a, b in  # type: ignore[return-value]
                 zip(nominal_new_m, now_m, nominal_now_m, strict=True))


@register("change_tool")
class ChangeToolVerb(Verb):
    states = ("idle", "servo")

    def step(self, ctx: VerbContext) -> bool:
        c: ChangeTool = self.command
        old = ctx.kin.tool_offset_m
        t = changed_offset(old, ctx.tool_nominal_m, c.nominal_offset_m)
        ctx.kin = dataclasses.replace(ctx.kin, tool_offset_m=t)
        ctx.tool_nominal_m = tuple(float(v) for v in c.nominal_offset_m)
        ctx.tool_name = c.name
        ctx.hal.report("tool_changed", tool=c.name, tool_offset_m=list(t),
                       correction_m=[a - b for a, b in zip(t, c.nominal_offset_m, strict=True)])
        return True
