"""The femur moving in its fixator: a rigid displacement of the bone block and its pins.

The fixator (the `holder` box) stays where it is; what it holds, the bone's surface, the voxel
bone and the locator pins, moves as one rigid body.  A displacement is given as a rotation
about the CT origin (the femur's placed frame, `femur.pose`), axes of the base frame, followed
by a translation; it is always measured from the block's placement, never accumulated, so
setting the same displacement twice is the same as once and zero puts the block back.

May touch: the workspace's femur primitives (replaced by name through `Workspace.add`), its
pin list and the bone's displacement (`Bone.set_displacement`).  The contact state that moves
with the bone (the cutting dashpot's node) is carried by the plant.
"""

from __future__ import annotations

from collections.abc import Sequence

from plant.contact import Primitive
from plant.posed import Mat3, Posed, apply, matmul, rotation_zyx
from plant.workspace import Workspace

_IDENTITY: Mat3 = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
FEMUR_PARTS = ("bone_surface",)   # besides the pins: what the fixator holds


def displaced(prim: Primitive, rotation: Mat3, origin: Sequence[float]) -> Primitive:
    """`prim` moved by p -> R p + origin (a placed primitive keeps a single `Posed` layer)."""
    if isinstance(prim, Posed):
        return Posed(prim.inner, matmul(rotation, prim.r), apply(rotation, origin, prim.o))
    return Posed(prim, rotation, origin)


def rigid_motion(pivot_m: Sequence[float], translation_m: Sequence[float],
                 rotation_rad: Sequence[float]) -> tuple[Mat3, tuple[float, float, float]]:
    """(R, o) of p -> R (p - pivot) + pivot + translation, R = Rz Ry Rx of `rotation_rad`."""
    r = rotation_zyx(*(float(a) for a in rotation_rad))
    rp = apply(r, (0.0, 0.0, 0.0), pivot_m)
    o = tuple(float(c) - a + float(t) for c, a, t in zip(pivot_m, rp, translation_m,
                                                          strict=True))
    return r, o  # type: ignore[return-value]


class FemurMotion:
    """The femur block as placed, and the one function that displaces it."""

    def __init__(self, workspace: Workspace, pivot_m: Sequence[float]) -> None:
        self._ws = workspace
        self._pivot = tuple(float(v) for v in pivot_m)
        self._parts = {n: workspace.primitives[n] for n in FEMUR_PARTS
                       if n in workspace.primitives}
        self._pins = list(workspace.pins)
        self._probe_only = {n for n in self._parts if n in workspace.probe_only}
        self.rotation: Mat3 = _IDENTITY
        self.origin: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def names(self) -> tuple[str, ...]:
        """Names of the primitives that move with the femur."""
        return (*self._parts, *(p.name for p in self._pins))

    def set(self, translation_m: Sequence[float], rotation_rad: Sequence[float]) -> None:
        """Place the block displaced by (translation, rotation about the CT origin) from
        where it was placed."""
        r, o = rigid_motion(self._pivot, translation_m, rotation_rad)
        back = r == _IDENTITY and not any(o)
        self.rotation, self.origin = r, o
        ws = self._ws
        pins = []
        for pin in self._pins:
            moved = pin if back else displaced(pin, r, o)
            pins.append(moved)
            ws.add(moved)
        ws.pins[:] = pins
        for name, prim in self._parts.items():
            ws.add(prim if back else displaced(prim, r, o), name in self._probe_only)
        if ws.bone is not None:
            ws.bone.set_displacement(r, o)
            ws.bone = ws.bone   # a new version: cached clearances near the bone are stale
