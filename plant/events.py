"""Plant events that change the physical world under a running system (faults use them).

`PlantEvents` is mixed into `plant.plant.Plant`: a tool breaks (its geometry and mass change,
`break_tool`), a region of the bone is harder than the rest (`add_bone_hard_spot`), the femur
moves in its fixator (`set_femur_displacement`).  Each acts on the physics only; what the
controller learns of it comes through the sensors, as on the real robot.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import replace

from plant.config import ToolSpec
from plant.femur_motion import FemurMotion
from plant.posed import apply, rotation_zyx

# The shortest slender shaft a broken tool keeps below the sensor (its compliance formula
# needs a positive length).
MIN_SHAFT_M = 0.005


def broken_tool(tool: ToolSpec, length_lost_m: float, radius_m: float, mass_lost_kg: float,
                cuts: bool) -> ToolSpec:
    """The tool after its end broke off: the sphere at its end is `length_lost_m` nearer the
    wrist along the tool's axis and has radius `radius_m` (the fracture surface, rounded), the
    lost piece (at the old sphere centre) takes its mass out of the tool's mass and centre of
    mass, the slender shaft is that much shorter, and the stub cuts only if `cuts`."""
    n = math.sqrt(sum(c * c for c in tool.offset_m))
    if not 0.0 <= length_lost_m < n:
        raise ValueError(f"length_lost_m: must be in [0, {n:g}) for tool {tool.name!r}")
    if not radius_m > 0.0:
        raise ValueError("radius_m: must be > 0")
    if not 0.0 <= mass_lost_kg < tool.mass_kg:
        raise ValueError(f"mass_lost_kg: must be in [0, {tool.mass_kg:g}) for tool "
                         f"{tool.name!r}")
    k = (n - length_lost_m) / n
    m = tool.mass_kg - mass_lost_kg
    com = tuple((tool.mass_kg * c - mass_lost_kg * o) / m
                for c, o in zip(tool.com_m, tool.offset_m, strict=True))
    return replace(tool, offset_m=tuple(k * c for c in tool.offset_m), radius_m=radius_m,
                   mass_kg=m, com_m=com,
                   shaft_length_m=max(tool.shaft_length_m - length_lost_m, MIN_SHAFT_M),
                   cutter=tool.cutter and cuts)


class PlantEvents:
    """Plant events of `Plant` (see the module docstring); uses the plant's internals."""

    _femur_motion: FemurMotion | None = None

    def break_tool(self, length_lost_m: float, radius_m: float, mass_lost_kg: float,
                   cuts: bool = False) -> None:
        """Plant event "tool break": the mounted tool loses its end (`broken_tool`).  It stays
        broken until a tool is mounted again (`select_tool`)."""
        self._mount(broken_tool(self._tool, length_lost_m, radius_m,  # type: ignore[attr-defined]
                                mass_lost_kg, cuts))

    def add_bone_hard_spot(self, centre_ct_m: Sequence[float], radius_m: float,
                           scale: float) -> Callable[[], None]:
        """Plant event "local hard spot": the bone within `radius_m` of `centre_ct_m` (CT
        frame: p_base = R p_ct + t of `femur.pose`) has its hardness multiplied by `scale`.
        Returns the function that takes the spot away (what was cut stays cut).  A femur
        without a voxel bone (a posed block, which is not milled) has no bone to harden."""
        bone = self.workspace.bone  # type: ignore[attr-defined]
        if bone is None:
            return lambda: None
        pose = self.cfg.femur.pose  # type: ignore[attr-defined]
        centre = apply(rotation_zyx(*pose[3:6]), pose[0:3], centre_ct_m)
        restore = bone.scale_region(centre, radius_m, scale)
        self._invalidate()  # type: ignore[attr-defined]

        def remove() -> None:
            restore()
            self._invalidate()  # type: ignore[attr-defined]

        return remove

    def set_femur_displacement(self, translation_m: Sequence[float],
                               rotation_rad: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
        """Plant event "femur moves in its fixator": the bone, its surface and its pins are
        displaced from where they were placed by a rotation (rx, ry, rz, rad, R = Rz Ry Rx,
        base-frame axes) about the CT origin, then `translation_m` (base frame).  Absolute:
        zero puts the femur back.  The holder stays; the cut front moves with the bone."""
        ws = self.workspace  # type: ignore[attr-defined]
        if self._femur_motion is None:
            self._femur_motion = FemurMotion(ws, self.cfg.femur.pose[0:3])  # type: ignore
        fm = self._femur_motion
        r0, o0 = fm.rotation, fm.origin
        fm.set(translation_m, rotation_rad)
        tc = self._contact  # type: ignore[attr-defined]
        node = tc.cutting.node
        if node is not None:
            # the dashpot's far node is the cut front in the bone: carry it along
            d = (node[0] - o0[0], node[1] - o0[1], node[2] - o0[2])
            local = tuple(r0[0][i] * d[0] + r0[1][i] * d[1] + r0[2][i] * d[2]
                          for i in range(3))
            tc.cutting.node = apply(fm.rotation, fm.origin, local)
        for name in fm.names:
            tc.forget(name)   # friction anchors on a moved surface: stuck again from here
        self._invalidate()  # type: ignore[attr-defined]

    def femur_displacement(self) -> tuple[tuple[tuple[float, ...], ...], tuple[float, ...]]:
        """Truth: the femur's displacement (R, o) from its placement, p -> R p + o."""
        if self._femur_motion is None:
            return ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)), (0.0, 0.0, 0.0)
        return self._femur_motion.rotation, self._femur_motion.origin
