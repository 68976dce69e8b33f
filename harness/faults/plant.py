"""Plant events as faults, through the plant's public event API: the bone turns hard (the
whole field multiplied, `Plant.set_bone_hardness_scale`), an unexpected obstacle (a
retractor blade) appears in the workspace (`Plant.add_primitive`)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from harness.faults import register
from harness.faults.base import Fault, FaultContext, Match, param
from plant.workspace import retractor


@register
@dataclass(frozen=True)
class HardBone(Fault):
    """The bone is harder than planned (sclerotic bone): its hardness field is multiplied."""

    name = "plant.hard_bone"
    summary = "the bone's hardness is multiplied"
    scale: float = param(3.0, "factor on the bone's hardness field")

    def check(self) -> None:
        if not self.scale > 0:
            raise ValueError("scale: must be > 0")

    def start(self, ctx: FaultContext) -> Callable[[], None]:
        plant = ctx.system.plant_clock.sync()
        plant.set_bone_hardness_scale(self.scale)
        return lambda: ctx.system.plant_clock.sync().set_bone_hardness_scale(1.0)

    def detected_by(self) -> tuple[Match, ...]:
        return (Match("force_pause"), Match("force_stop"), Match("pause"))


@register
@dataclass(frozen=True)
class Obstacle(Fault):
    """A retractor blade (a thin steel plate held by soft tissue) appears in the workspace."""

    name = "plant.obstacle"
    summary = "an unexpected obstacle (retractor blade) appears"
    x_m: float = param(0.40, "blade centre x, base frame", "m")
    y_m: float = param(0.20, "blade centre y, base frame", "m")
    z_m: float = param(0.22, "blade centre z, base frame", "m")

    def start(self, ctx: FaultContext) -> Callable[[], None]:
        name = "fault_obstacle"
        ctx.system.plant_clock.sync().add_primitive(
            retractor(name, (self.x_m, self.y_m, self.z_m)))
        return lambda: ctx.system.plant_clock.sync().remove_primitive(name)

    def detected_by(self) -> tuple[Match, ...]:
        return (Match("force_pause"), Match("force_stop"), Match("pause"))
