"""The work cell (`Workspace`): named contact primitives, the femur block with its pins and bone.

Primitives can be added and removed at run time (an obstacle appears).  Queries go through
`candidates`, a bounding-box filter, so the cost of a step in free space is a few comparisons
per primitive.  `scan_hold` also returns the clearance: how far the sphere may move (in any
coordinate) before any candidate can appear, which lets the plant skip the query entirely while
the tool stays inside that cube.  `version` changes whenever the set of primitives (or the bone)
changes, which invalidates such a cached clearance.
"""

from __future__ import annotations

import math

from plant.bone import Bone
from plant.config import FEMUR_DEFAULT_POSE, PlantConfig
from plant.contact import Box, Cylinder, Material, Pin, Plane, Primitive
from plant.posed import Mat3, Posed, apply, axis_rotation, matmul, rotation_zyx

# Margin (m) added around bounding boxes: covers the tool's elastic deflection in one step.
BBOX_MARGIN_M = 0.005


class Workspace:
    """Named primitives plus the bone.  `probe_only` primitives are ignored by the cutter
    (the intact bone's box, which the burr replaces by the voxel cutting model)."""

    def __init__(self) -> None:
        self.primitives: dict[str, Primitive] = {}
        self.probe_only: set[str] = set()
        self.version = 0
        self._bone: Bone | None = None
        self.pins: list[Pin | Posed] = []  # a tilted pin is a posed one
        self._list: list[tuple[float, float, float, float, float, float, Primitive, bool]] = []
        self._planes: list[tuple[float, float, float, float, Primitive, bool, float]] = []

    @property
    def bone(self) -> Bone | None:
        """The voxel bone (cutting model), or None."""
        return self._bone

    @bone.setter
    def bone(self, b: Bone | None) -> None:
        self._bone = b
        self.version += 1

    def add(self, prim: Primitive, probe_only: bool = False) -> None:
        """Add (or replace) a primitive by its name."""
        self.primitives[prim.name] = prim
        if probe_only:
            self.probe_only.add(prim.name)
        else:
            self.probe_only.discard(prim.name)
        self._rebuild()

    def remove(self, name: str) -> None:
        """Remove a primitive (no error if absent: removing an obstacle twice is harmless)."""
        self.primitives.pop(name, None)
        self.probe_only.discard(name)
        self._rebuild()

    def _rebuild(self) -> None:
        m = BBOX_MARGIN_M
        self.version += 1
        # Planes have unbounded boxes: test their distance instead.  The last field is the
        # normal's 1-norm: a move of at most e per coordinate changes n.p by at most |n|_1 e.
        self._planes = [(p.nx, p.ny, p.nz, p.d + m, p, n in self.probe_only,
                         abs(p.nx) + abs(p.ny) + abs(p.nz))
                        for n, p in self.primitives.items() if isinstance(p, Plane)]
        self._list = [(p.bbox[0] - m, p.bbox[1] - m, p.bbox[2] - m,
                       p.bbox[3] + m, p.bbox[4] + m, p.bbox[5] + m, p, n in self.probe_only)
                      for n, p in self.primitives.items() if not isinstance(p, Plane)]

    def candidates(self, x: float, y: float, z: float, r: float,
                   cutter: bool) -> list[Primitive]:
        """Primitives whose (inflated) bounding box contains the sphere."""
        out = []
        for nx, ny, nz, d, p, probe_only, _ in self._planes:
            if nx * x + ny * y + nz * z - r < d and not (cutter and probe_only):
                out.append(p)
        for x0, y0, z0, x1, y1, z1, p, probe_only in self._list:
            if (x + r < x0 or x - r > x1 or y + r < y0 or y - r > y1
                    or z + r < z0 or z - r > z1):
                continue
            if cutter and probe_only:
                continue
            out.append(p)
        return out

    def scan_hold(self, x: float, y: float, z: float, r: float,
                  cutter: bool) -> tuple[list[Primitive], float, float]:
        """Candidates near the sphere, the clearance (while the sphere centre moves by less
        than it in every coordinate the candidate list stays empty; meaningful only when it
        is empty), and the hold: while the sphere centre moves by less than it in every
        coordinate, the candidate list stays the same (the smallest margin of every
        primitive, inside or outside its inflated box, to changing sides)."""
        out = []
        clear = math.inf
        hold = math.inf
        for nx, ny, nz, d, p, probe_only, n1 in self._planes:
            if cutter and probe_only:
                continue
            s = nx * x + ny * y + nz * z - r
            if s < d:
                out.append(p)
                s = (d - s) / n1
                if s < hold:
                    hold = s
            else:
                s = (s - d) / n1
                if s < clear:
                    clear = s
        for x0, y0, z0, x1, y1, z1, p, probe_only in self._list:
            if cutter and probe_only:
                continue
            if (x + r < x0 or x - r > x1 or y + r < y0 or y - r > y1
                    or z + r < z0 or z - r > z1):
                g = max(x0 - (x + r), (x - r) - x1, y0 - (y + r), (y - r) - y1,
                        z0 - (z + r), (z - r) - z1)
                if g < clear:
                    clear = g
                continue
            g = min((x + r) - x0, x1 - (x - r), (y + r) - y0, y1 - (y - r), (z + r) - z0,
                    z1 - (z - r))
            if g < hold:
                hold = g
            out.append(p)
        return out, clear, (clear if clear < hold else hold)


def retractor(name: str = "retractor", centre_m: tuple[float, float, float] = (0.56, 0.0, 0.13),
              half_size_m: tuple[float, float, float] = (0.03, 0.002, 0.02),
              stiffness_n_per_m: float = 2.0e4) -> Box:
    """A soft-tissue retractor blade: a thin steel plate held by soft tissue.  The contact
    stiffness is how firmly it is held (2e4 N/m: soft tissue; ~2e6 N/m: clamped rigidly);
    tangential stiffness half of it."""
    if stiffness_n_per_m <= 0:
        raise ValueError("retractor stiffness must be > 0")
    cx, cy, cz = centre_m
    hx, hy, hz = half_size_m
    return Box(name, (cx - hx, cy - hy, cz - hz), (cx + hx, cy + hy, cz + hz),
               Material(stiffness_n_per_m=stiffness_n_per_m,
                        tangential_n_per_m=0.5 * stiffness_n_per_m, friction=0.3,
                        damping_s_per_m=10.0))


def build_default(cfg: PlantConfig) -> Workspace:
    """Table, femur holder, bone block (probe contact + voxel bone), three pins, post."""
    ws = Workspace()
    c = cfg.contact
    std = Material(c.stiffness_n_per_m, c.stiffness_n_per_m * c.tangential_ratio,
                   c.friction, c.damping_s_per_m)
    pin_mat = Material(c.pin_stiffness_n_per_m, c.pin_stiffness_n_per_m * c.tangential_ratio,
                       c.pin_friction, c.damping_s_per_m)
    f = cfg.femur
    ws.add(Plane("table", (0.0, 0.0, cfg.geometry.table_height_m), (0.0, 0.0, 1.0), std))
    rot = rotation_zyx(*f.pose[3:6])
    t = f.pose[0:3]
    default = tuple(f.pose) == FEMUR_DEFAULT_POSE
    d = FEMUR_DEFAULT_POSE[0:3]

    def placed(box_lo, box_hi, name: str) -> Primitive:
        if default:
            return Box(name, box_lo, box_hi, std)
        lo = tuple(a - b for a, b in zip(box_lo, d, strict=True))
        hi = tuple(a - b for a, b in zip(box_hi, d, strict=True))
        return Posed(Box(name, lo, hi, std), rot, t)

    ws.add(placed(f.holder_min_m, f.holder_max_m, "holder"))
    # The probe touches the block's surface; the cutter cuts the voxel bone (in any pose).
    ws.add(placed(f.bone_min_m, f.bone_max_m, "bone_surface"), probe_only=True)
    ws.bone = Bone(f)
    for i, (c_ct, a_ct) in enumerate(zip(f.pins_ct_m, f.pin_axes_ct, strict=True)):
        r_pin = matmul(rot, axis_rotation(a_ct))
        origin = apply(rot, t, c_ct)
        name = f"pin{i + 1}"
        pin: Pin | Posed
        if r_pin == ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)):
            pin = Pin(name, origin[0:2], origin[2], f.pin_radius_m, f.pin_length_m,
                      f.socket_radius_m, f.socket_half_angle_rad, pin_mat)
        else:
            pin = Posed(Pin(name, (0.0, 0.0), 0.0, f.pin_radius_m, f.pin_length_m,
                            f.socket_radius_m, f.socket_half_angle_rad, pin_mat), r_pin, origin)
        ws.pins.append(pin)
        ws.add(pin)
    p = cfg.post
    ws.add(Cylinder("post", p.centre_xy_m, cfg.geometry.table_height_m, p.radius_m,
                     p.height_m, Material(2.0e6, 1.0e6, c.friction, c.damping_s_per_m)))
    return ws


def pin_extender(cfg: PlantConfig, pin) -> Posed:
    """The pin extender seated in a pin's socket (paper 3.3, Figure 3a): a steel rod along
    the pin's axis from the socket mouth to `femur.extender_length_m` out of it."""
    f = cfg.femur
    r: Mat3 = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    o = pin.axis_point()
    if isinstance(pin, Posed):
        r = pin.r
    rod = Cylinder(f"extender_{pin.name}", (0.0, 0.0), 0.0, f.extender_radius_m,
                   f.extender_length_m, Material(2.0e6, 1.0e6, cfg.contact.friction,
                                                 cfg.contact.damping_s_per_m))
    return Posed(rod, r, o)
