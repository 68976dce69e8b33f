"""Plant events as faults, through the plant's public event API: the bone turns hard (the
whole field multiplied, `Plant.set_bone_hardness_scale`) or harder in one place
(`Plant.add_bone_hard_spot`), an unexpected obstacle (a retractor blade) appears in the
workspace (`Plant.add_primitive`), the tool breaks (`Plant.break_tool`), the femur moves in
its fixator (`Plant.set_femur_displacement`).  The firmware learns of any of them only through
its sensors."""

from __future__ import annotations

from collections.abc import Callable, Generator
from dataclasses import dataclass
from typing import Any

from emulator.clock import ns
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


_FORCE_EVENTS = (Match("force_pause"), Match("force_stop"), Match("pause"))


@register
@dataclass(frozen=True)
class HardSpot(Fault):
    """A local hard spot (a sclerotic island, an old fracture callus): the bone within a ball
    (centre in the CT frame: origin at the centre of the bone block's top face, z out of the
    bone) is harder by `scale`; the rest of the bone is as planned."""

    name = "plant.hard_spot"
    summary = "a ball of the bone is harder"
    x_m: float = param(0.0, "spot centre x, CT frame", "m")
    y_m: float = param(0.0, "spot centre y, CT frame", "m")
    z_m: float = param(-0.004, "spot centre z, CT frame (negative: below the top face)", "m")
    radius_m: float = param(0.004, "spot radius", "m")
    scale: float = param(4.0, "factor on the hardness inside the spot")

    def check(self) -> None:
        if not self.radius_m > 0:
            raise ValueError("radius_m: must be > 0")
        if not self.scale > 0:
            raise ValueError("scale: must be > 0")

    def start(self, ctx: FaultContext) -> Callable[[], None]:
        remove = ctx.system.plant_clock.sync().add_bone_hard_spot(
            (self.x_m, self.y_m, self.z_m), self.radius_m, self.scale)

        def clear() -> None:
            ctx.system.plant_clock.sync()
            remove()

        return clear

    def detected_by(self) -> tuple[Match, ...]:
        return _FORCE_EVENTS


@register
@dataclass(frozen=True)
class ToolBreak(Fault):
    """The mounted tool (burr or ball probe) breaks: its end, `length_lost_m` of it with
    `mass_lost_kg`, falls off; what is left ends in a rounded stub of `radius_m` that does not
    cut (unless `cuts`).  The force sensor feels the lighter tool and the stub's contacts; the
    controller still believes in the whole tool.  With `for=` a new tool is mounted when the
    fault ends."""

    name = "plant.tool_break"
    summary = "the tool breaks: shorter, lighter, a stub that does not cut"
    length_lost_m: float = param(0.006, "length of the piece that breaks off", "m")
    radius_m: float = param(0.0015, "radius of the stub's rounded end", "m")
    mass_lost_kg: float = param(0.005, "mass of the piece that breaks off", "kg")
    cuts: bool = param(False, "the stub still cuts bone (a chipped burr)")

    def check(self) -> None:
        if not 0.0 <= self.length_lost_m <= 0.1:
            raise ValueError("length_lost_m: 0..0.1")
        if not self.radius_m > 0:
            raise ValueError("radius_m: must be > 0")
        if not 0.0 <= self.mass_lost_kg <= 0.3:
            raise ValueError("mass_lost_kg: 0..0.3")

    def start(self, ctx: FaultContext) -> Callable[[], None]:
        plant = ctx.system.plant_clock.sync()
        tool = plant.tool
        plant.break_tool(self.length_lost_m, self.radius_m, self.mass_lost_kg, self.cuts)
        return lambda: ctx.system.plant_clock.sync().select_tool(tool)


# How often a slipping femur's pose is updated, and how often a fixator under a holding force
# looks at the contact force: finer than any servo rate of the arm (1 kHz joint servo).
SLIP_STEP_S = 0.5e-3


@register
@dataclass(frozen=True)
class FemurSlip(Fault):
    """The femur moves in its fixator: the bone, its surface and its pins are displaced by
    (dx, dy, dz) (base frame) after a rotation (rx, ry, rz: R = Rz Ry Rx, base-frame axes)
    about the CT origin.  The slip happens at the trigger, or with `holding_force_n` > 0 at
    the first instant after it that the tool's contact force exceeds the fixator's holding
    force; it is a step (`slip_s` = 0) or a motion at a constant rate taking `slip_s`.  The
    holder stays where it is.  With `for=` the femur springs back when the fault ends."""

    name = "plant.femur_slip"
    summary = "the femur moves in its fixator (a step or a slide, at a trigger or a force)"
    dx_m: float = param(0.002, "translation x, base frame", "m")
    dy_m: float = param(0.0, "translation y, base frame", "m")
    dz_m: float = param(0.0, "translation z, base frame", "m")
    rx_rad: float = param(0.0, "rotation about base x through the CT origin", "rad")
    ry_rad: float = param(0.0, "rotation about base y through the CT origin", "rad")
    rz_rad: float = param(0.0, "rotation about base z through the CT origin", "rad")
    slip_s: float = param(0.0, "time the slip takes at a constant rate (0: a step)", "s")
    holding_force_n: float = param(0.0, "contact force that makes the fixator let go "
                                        "(0: it lets go at the trigger)", "N")

    def check(self) -> None:
        if self.slip_s < 0:
            raise ValueError("slip_s: must be >= 0")
        if self.holding_force_n < 0:
            raise ValueError("holding_force_n: must be >= 0")
        if max(abs(self.rx_rad), abs(self.ry_rad), abs(self.rz_rad)) > 0.5:
            raise ValueError("rx_rad, ry_rad, rz_rad: within +-0.5 rad")

    def displacement(self, fraction: float) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """(translation, rotation) after `fraction` (0..1) of the slip."""
        f = min(max(fraction, 0.0), 1.0)
        return ((f * self.dx_m, f * self.dy_m, f * self.dz_m),
                (f * self.rx_rad, f * self.ry_rad, f * self.rz_rad))

    def start(self, ctx: FaultContext) -> Callable[[], None]:
        system = ctx.system
        state = {"on": True}
        system.env.process(self._slip(system, state))

        def clear() -> None:
            state["on"] = False
            system.plant_clock.sync().set_femur_displacement((0.0, 0.0, 0.0))

        return clear

    def _slip(self, system: Any, state: dict[str, bool]) -> Generator[Any, Any, None]:
        env = system.env
        step_ns = ns(SLIP_STEP_S)
        if self.holding_force_n > 0:
            while state["on"] and (system.plant_clock.sync().probe().contact_force_n
                                   <= self.holding_force_n):
                yield env.timeout(step_ns)
        t0 = env.now
        while state["on"]:
            fraction = 1.0 if self.slip_s == 0 else (env.now - t0) / ns(self.slip_s)
            system.plant_clock.sync().set_femur_displacement(*self.displacement(fraction))
            if fraction >= 1.0:
                return
            yield env.timeout(step_ns)
