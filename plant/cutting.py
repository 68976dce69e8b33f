"""Cutting: the spinning (or stalled) burr in the voxel bone, as a dashpot behind the tool.

May touch: its own state (the dashpot's far node, the cached engagement coefficient, the
removed volume) and the bone it cuts (`Bone.remove_sphere`).  The tool point, its velocity, the
end-effector compliance and the spindle speed come in as arguments.
"""

from __future__ import annotations

import math
from typing import Final

from plant.bone import Bone
from plant.config import PlantConfig
from plant.linalg3 import solve3

# Final: compiled, the numbers are constants in the code rather than module-dict lookups.
CUT_LOOKAHEAD_M: Final = 5.0e-4  # engagement is sampled on a shell this far outside the burr
_CUT_UPDATE_M: Final = 5.0e-5    # re-evaluate burr engagement after this much burr travel
_FAR = (1e9, 1e9, 1e9)  # "never evaluated here": farther than any update distance


class Cutting:
    """The burr's dashpot: coefficient c * hardness from the engagement, node state."""

    def __init__(self, cfg: PlantConfig) -> None:
        self._min_rpm = cfg.spindle.cutting_min_rpm
        self._cut_coef = cfg.femur.cutting_damping_n_s_per_m
        self._stall_coef = cfg.femur.stalled_damping_n_s_per_m
        self.removed_m3 = 0.0
        self.reset()

    def reset(self) -> None:
        """Forget the dashpot state (new pose or tool); the removed volume stays."""
        self.node: tuple[float, float, float] | None = None
        self._c = 0.0
        self._spinning = False
        self._removed_at = _FAR
        self.invalidate()

    def invalidate(self) -> None:
        """The bone changed (hardness, voxels): re-evaluate the engagement at the next step."""
        self._eval_at = _FAR

    @staticmethod
    def reach(bone: Bone, x: float, y: float, z: float, r: float, clear: float,
              hold: float) -> tuple[bool, float, float]:
        """Is the burr (centre x, y, z, radius r) near enough the bone's box to cut, and the
        clearance and hold (see `Workspace.scan_hold`) narrowed by the distance to that box."""
        bb = bone.bbox
        ra = r + CUT_LOOKAHEAD_M
        la = CUT_LOOKAHEAD_M
        cutting = not (x + r + la < bb[0] or x - r - la > bb[3] or y + r + la < bb[1]
                       or y - r - la > bb[4] or z + r + la < bb[2] or z - r - la > bb[5])
        if not cutting:
            gap = max(bb[0] - (x + ra), (x - ra) - bb[3], bb[1] - (y + ra),
                      (y - ra) - bb[4], bb[2] - (z + ra), (z - ra) - bb[5])
            if gap < clear:
                clear = gap
        else:
            gap = min((x + ra) - bb[0], bb[3] - (x - ra), (y + ra) - bb[1],
                      bb[4] - (y - ra), (z + ra) - bb[2], bb[5] - (z - ra))
        if gap < hold:
            hold = gap
        return cutting, clear, hold

    def force(self, bone: Bone, r: float, rpm: float, h: float, p0x: float, p0y: float,
              p0z: float, vtx: float, vty: float, vtz: float,
              cb: tuple[float, ...]) -> tuple[float, float, float]:
        """Burr in bone: a dashpot (c * hardness) in series with the tool, implicit Euler.

        With deflection e = p0 - node:  (C + (h/c) I) F = -(p0 - node_old),  node = p0 + C F.
        Returns the force of the bone on the tool; removes the bone the burr sweeps.
        """
        node = self.node or (p0x, p0y, p0z)
        ev = self._eval_at
        spinning = rpm >= self._min_rpm
        # Re-evaluate the engagement when the burr has moved or the spindle state changed
        # (a stalled burr does not move, so motion alone would never notice the spin-up).
        if (spinning != self._spinning
                or abs(node[0] - ev[0]) + abs(node[1] - ev[1]) + abs(node[2] - ev[2])
                > _CUT_UPDATE_M):
            self._c = self._engagement_damping(bone, r, spinning, node, p0x, p0y, p0z,
                                               vtx, vty, vtz)
            self._eval_at = node
            self._spinning = spinning
        c = self._c
        if c <= 0.0:
            self.node = None
            return (0.0, 0.0, 0.0)
        a = h / c
        c00, c01, c02, c11, c12, c22 = cb
        fx, fy, fz = solve3(c00 + a, c01, c02, c01, c11 + a, c12, c02, c12, c22 + a,
                            node[0] - p0x, node[1] - p0y, node[2] - p0z)
        nx = p0x + c00 * fx + c01 * fy + c02 * fz
        ny = p0y + c01 * fx + c11 * fy + c12 * fz
        nz = p0z + c02 * fx + c12 * fy + c22 * fz
        self.node = (nx, ny, nz)
        if spinning:
            ra = self._removed_at
            if abs(nx - ra[0]) + abs(ny - ra[1]) + abs(nz - ra[2]) > 0.5 * bone.voxel:
                self.removed_m3 += bone.remove_sphere(nx, ny, nz, r)
                self._removed_at = (nx, ny, nz)
        return (fx, fy, fz)

    def _engagement_damping(self, bone: Bone, r: float, spinning: bool,
                            node: tuple[float, float, float], p0x: float, p0y: float,
                            p0z: float, vtx: float, vty: float, vtz: float) -> float:
        """Cutting dashpot coefficient from the material ahead of the burr.

        Engagement is the cosine-weighted fraction of the leading hemisphere (direction of the
        push on the burr, else of its motion) of a shell just outside the burr that is bone,
        times the hardness there: that is the projected area that must be cut per unit feed.
        """
        r = r + CUT_LOOKAHEAD_M
        dx, dy, dz = p0x - node[0], p0y - node[1], p0z - node[2]
        n = math.sqrt(dx * dx + dy * dy + dz * dz)
        if n < 1e-9:
            dx, dy, dz = vtx, vty, vtz
            n = math.sqrt(dx * dx + dy * dy + dz * dz)
        if n < 1e-9:
            return 0.0
        dx, dy, dz = dx / n, dy / n, dz / n
        total = 0.0
        weight = 0.0
        for sx, sy, sz in bone.directions:
            cosang = sx * dx + sy * dy + sz * dz
            if cosang <= 0.0:
                continue
            weight += cosang
            total += cosang * bone.hardness_at(node[0] + r * sx, node[1] + r * sy,
                                               node[2] + r * sz)
        if weight <= 0.0 or total <= 0.0:
            return 0.0
        eng = total / weight
        return (self._cut_coef if spinning else self._stall_coef) * eng
