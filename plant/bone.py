"""Bone: an occupancy voxel grid with a hardness field, cut by the spinning burr.

The femur phantom is a block with a cortical shell (hardness 1) around a cancellous core
(hardness 0.25 by default).  Cutting is modelled as a dashpot between the burr and the material
(what machining models call a specific cutting force proportional to the feed rate): with the
spindle at speed the burr advances through bone at v = F / (c * H_eff), where H_eff is the
hardness-weighted fraction of the burr's volume that is occupied; with the spindle stopped it
barely creeps (c_stall).  The plant integrates that dashpot in series with the compliant tool
implicitly, so hard bone never forces a small step.

Material removal clears the voxels whose centres lie inside the burr sphere; every removal
position is recorded (the swept-sphere record), from which `overcut_m` computes how far the cut
went outside a planned cavity exactly (sphere sweep against the cavity's signed distance).

Three frames.  The grid is kept in the block's own frame (the base frame at the default pose,
where `bone_min_m`/`bone_max_m` are given).  The femur may stand in any pose (`femur.pose`):
the bone's frame is the base frame as the block was placed, reached from the grid by the pose,
a rigid transform, so a sphere stays a sphere and removal is exact in any pose.  Two plant
events change the bone after that: `scale_region` makes a ball of it harder (a local hard
spot), and `set_displacement` moves the whole block rigidly from where it was placed (the
femur slipping in its fixator).  Queries take base-frame points; the swept record keeps the
centres in the bone's frame, so a cavity cut in the wrong place of a slipped bone shows as
overcut against the plan.  `bbox` is the axis-aligned box around the block where it is now
(conservative: outside the block the hardness is 0).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from plant.config import FEMUR_DEFAULT_POSE, FemurBlockSpec
from plant.posed import apply, rotation_zyx


def _box(points: list[tuple[float, float, float]]) -> tuple[float, ...]:
    """The axis-aligned box (x0, y0, z0, x1, y1, z1) around `points`."""
    return (*(min(p[a] for p in points) for a in range(3)),
            *(max(p[a] for p in points) for a in range(3)))


def _sphere_samples(n_per_axis: int = 5) -> list[tuple[float, float, float]]:
    """Unit-sphere lattice used to estimate how much of the burr is inside material."""
    pts = []
    for i in range(n_per_axis):
        for j in range(n_per_axis):
            for k in range(n_per_axis):
                p = [(2.0 * (c + 0.5) / n_per_axis - 1.0) for c in (i, j, k)]
                if p[0] ** 2 + p[1] ** 2 + p[2] ** 2 <= 1.0:
                    pts.append((p[0], p[1], p[2]))
    return pts


def _sq(c: float) -> float:
    """c squared as numpy squares (c * c; Python's c ** 2 calls pow, which may round
    differently)."""
    return c * c


class Bone:
    """Voxel bone block with cortical shell and cancellous core."""

    def __init__(self, spec: FemurBlockSpec) -> None:
        self.spec = spec
        self.lo = np.array(spec.bone_min_m, dtype=float)
        self.hi = np.array(spec.bone_max_m, dtype=float)
        self.voxel = float(spec.voxel_m)
        shape = np.maximum(np.round((self.hi - self.lo) / self.voxel).astype(int), 1)
        self.shape = tuple(int(s) for s in shape)
        # The same numbers as plain floats and ints for the per-point lookups (an element of
        # `lo` is a numpy scalar: the same value, but each read and each operation on it goes
        # through numpy).
        self._x0, self._y0, self._z0 = (float(v) for v in self.lo)
        self._ni, self._nj, self._nk = self.shape
        # Hardness per voxel (0 = removed), built on first use: a run that never cuts (pin
        # finding, plain moves) does not pay for the ~4 M-voxel grid.  `_flat` reads the same
        # memory as a flat sequence of C floats (voxel (i, j, k) at (i nj + j) nk + k): the
        # numpy array stays the owner, so its in-place changes (cuts, hard spots) show there.
        self._hardness: np.ndarray | None = None
        self._flat: memoryview[float] | None = None
        self.initial_volume_m3 = float(np.prod(self.shape)) * self.voxel ** 3
        self.hardness_scale = 1.0     # "hard bone" plant event multiplies the field
        self.swept: list[tuple[float, float, float, float]] = []  # (x, y, z, radius)
        # Grid frame <- bone frame (the pose's inverse, rows of [R^T | off]); None at the
        # default pose.  The block's eight corners in the bone frame give `bbox`.
        self._to_block: tuple[tuple[float, ...], ...] | None = None
        self._corners = [(x, y, z) for x in (self._x0, float(self.hi[0]))
                         for y in (self._y0, float(self.hi[1]))
                         for z in (self._z0, float(self.hi[2]))]
        if tuple(spec.pose) != FEMUR_DEFAULT_POSE:
            self._pose_block(spec)
        self.bbox = _box(self._corners)
        # Rigid displacement of the block (p_base = R p_bone + o); None while in place.
        self._moved: tuple[tuple[tuple[float, float, float], ...],
                           tuple[float, float, float]] | None = None
        self._samples = _sphere_samples()
        # Unit directions (lattice points pushed to the sphere) for shell sampling.
        self.directions = [(x / n, y / n, z / n) for x, y, z in self._samples
                           if (n := math.sqrt(x * x + y * y + z * z)) > 0.3]

    @property
    def hardness(self) -> np.ndarray:
        """Relative hardness per voxel: cortical within the shell thickness of the block's
        surface, cancellous inside; 0 where the burr has removed material."""
        grid = self._hardness
        return grid if grid is not None else self._build()[0]

    def _build(self) -> tuple[np.ndarray, memoryview[float]]:
        """Make the hardness grid and its flat view (on first use).

        A voxel is cortical when its centre is nearer than the shell thickness to a face of
        the block, i.e. when that holds along some axis: the per-axis tests, or-ed over the
        grid, give the shell without the distance field's full-size float arrays."""
        spec = self.spec
        near = []
        for a, n in enumerate(self.shape):
            c = self.lo[a] + (np.arange(n) + 0.5) * self.voxel    # voxel centres on axis a
            near.append(np.minimum(c - self.lo[a], self.hi[a] - c) < spec.cortical_thickness_m)
        shell = near[0][:, None, None] | near[1][None, :, None] | near[2][None, None, :]
        grid = np.where(shell, np.float32(spec.cortical_hardness),
                        np.float32(spec.cancellous_hardness))   # C order, float32: as `_flat`
        flat = grid.data.cast("B").cast("f")
        self._hardness, self._flat = grid, flat
        return grid, flat

    def _pose_block(self, spec: FemurBlockSpec) -> None:
        """Grid frame <- bone frame: p_block = R^T (p - t) + d (d: the default pose's
        translation); the eight corners moved to the bone frame."""
        r = rotation_zyx(*spec.pose[3:6])
        t, d = spec.pose[0:3], FEMUR_DEFAULT_POSE[0:3]
        # Rows of R^T and the offset d - R^T t, so p_block = R^T p + off.
        rt = tuple(tuple(r[j][i] for j in range(3)) for i in range(3))
        off = tuple(d[i] - sum(rt[i][j] * t[j] for j in range(3)) for i in range(3))
        self._to_block = tuple((*rt[i], off[i]) for i in range(3))
        posed = (np.asarray(self._corners) - np.asarray(d)) @ np.asarray(r).T + np.asarray(t)
        self._corners = [(float(c[0]), float(c[1]), float(c[2])) for c in posed]

    def _block(self, x: float, y: float, z: float) -> tuple[float, float, float]:
        """A bone-frame point in the grid's frame (identity at the default pose)."""
        m = self._to_block
        if m is None:
            return x, y, z
        a, b, c = m
        return (a[0] * x + a[1] * y + a[2] * z + a[3], b[0] * x + b[1] * y + b[2] * z + b[3],
                c[0] * x + c[1] * y + c[2] * z + c[3])

    def set_displacement(self, rotation: tuple[tuple[float, float, float], ...],
                         origin_m: tuple[float, float, float]) -> None:
        """Move the block rigidly: a bone-frame point p is at R p + origin in the base frame
        (identity and zero: back in place)."""
        identity = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
        ox, oy, oz = origin_m
        o = (float(ox), float(oy), float(oz))
        if tuple(map(tuple, rotation)) == identity and not any(o):
            self._moved = None
        else:
            r = tuple((float(a), float(b), float(c)) for a, b, c in rotation)
            self._moved = (r, o)
        self.bbox = _box([self.to_base(c) for c in self._corners])

    def to_base(self, p: tuple[float, float, float]) -> tuple[float, float, float]:
        """A bone-frame point in the base frame (the block's displacement applied)."""
        if self._moved is None:
            return (float(p[0]), float(p[1]), float(p[2]))
        r, o = self._moved
        return apply(r, o, p)

    def to_bone(self, x: float, y: float, z: float) -> tuple[float, float, float]:
        """A base-frame point in the bone's frame (R^T (p - o))."""
        if self._moved is None:
            return (x, y, z)
        r, o = self._moved
        dx, dy, dz = x - o[0], y - o[1], z - o[2]
        return (r[0][0] * dx + r[1][0] * dy + r[2][0] * dz,
                r[0][1] * dx + r[1][1] * dy + r[2][1] * dz,
                r[0][2] * dx + r[1][2] * dy + r[2][2] * dz)

    def scale_region(self, centre_m: tuple[float, float, float], radius_m: float,
                     scale: float) -> Callable[[], None]:
        """Multiply the hardness of the voxels whose centres lie within `radius_m` of
        `centre_m` (bone frame) by `scale`: a local hard spot.  Returns the function that
        gives the still-uncut voxels of the region their hardness back."""
        if not (radius_m > 0 and scale > 0):
            raise ValueError("scale_region: radius_m and scale must be > 0")
        x, y, z = (float(v) for v in centre_m)
        sl, mask = self._ball(*self._block(x, y, z), radius_m)
        if mask is None:
            return lambda: None
        block = self.hardness[sl]
        before = block[mask].copy()
        block[mask] = before * np.float32(scale)

        def restore() -> None:
            b = self.hardness[sl]
            cut = b[mask] == 0.0
            b[mask] = np.where(cut, 0.0, before)

        return restore

    def _ball(self, x: float, y: float, z: float,
              r: float) -> tuple[tuple[slice, slice, slice], np.ndarray | None]:
        """Index box and mask of the voxels whose centres are within r of (x, y, z), grid
        frame (mask None: none of them).

        Per axis the squared offsets of the voxel centres, (lo + (i + 0.5) voxel - x)^2, are
        a dozen numbers, worked out in plain floats (numpy's per-call overhead would cost more
        than the arithmetic); the mask is then (di + dj) + dk <= r^2 over the box."""
        v = self.voxel
        i0 = max(int((x - r - self._x0) / v), 0)
        j0 = max(int((y - r - self._y0) / v), 0)
        k0 = max(int((z - r - self._z0) / v), 0)
        i1 = min(int((x + r - self._x0) / v) + 1, self._ni)
        j1 = min(int((y + r - self._y0) / v) + 1, self._nj)
        k1 = min(int((z + r - self._z0) / v) + 1, self._nk)
        sl = (slice(i0, i1), slice(j0, j1), slice(k0, k1))
        if i0 >= i1 or j0 >= j1 or k0 >= k1:
            return sl, None
        di = np.array([_sq(self._x0 + (i + 0.5) * v - x) for i in range(i0, i1)])
        dj = np.array([_sq(self._y0 + (j + 0.5) * v - y) for j in range(j0, j1)])
        dk = np.array([_sq(self._z0 + (k + 0.5) * v - z) for k in range(k0, k1)])
        return sl, di[:, None, None] + dj[None, :, None] + dk <= r * r

    def _cell(self, x: float, y: float, z: float) -> int:
        """Flat index (into `_flat`) of the voxel holding a grid-frame point, -1 outside."""
        i = int((x - self._x0) / self.voxel)
        j = int((y - self._y0) / self.voxel)
        k = int((z - self._z0) / self.voxel)
        if x < self._x0 or y < self._y0 or z < self._z0:
            return -1
        if i >= self._ni or j >= self._nj or k >= self._nk:
            return -1
        return (i * self._nj + j) * self._nk + k

    def hardness_at(self, x: float, y: float, z: float) -> float:
        """Relative hardness at a point (0 outside or where removed)."""
        if self._moved is not None:
            x, y, z = self.to_bone(x, y, z)
        if self._to_block is not None:
            x, y, z = self._block(x, y, z)
        cell = self._cell(x, y, z)
        if cell < 0:
            return 0.0
        flat = self._flat
        if flat is None:
            flat = self._build()[1]
        return float(flat[cell]) * self.hardness_scale

    def engagement(self, x: float, y: float, z: float, r: float) -> float:
        """Hardness-weighted fraction of the sphere (centre, radius) that is inside bone."""
        lo, hi = self.bbox[:3], self.bbox[3:]
        if (x + r < lo[0] or x - r > hi[0] or y + r < lo[1] or y - r > hi[1]
                or z + r < lo[2] or z - r > hi[2]):
            return 0.0
        total = 0.0
        for sx, sy, sz in self._samples:
            total += self.hardness_at(x + r * sx, y + r * sy, z + r * sz)
        return total / len(self._samples)

    def remove_sphere(self, x: float, y: float, z: float, r: float) -> float:
        """Clear the voxels whose centres are inside the sphere (centre in the base frame);
        returns the removed volume m^3.  The swept record keeps the centre in the bone's
        frame."""
        x, y, z = self.to_bone(x, y, z)
        self.swept.append((x, y, z, r))
        sl, mask = self._ball(*self._block(x, y, z), r)
        if mask is None:
            return 0.0
        block = self.hardness[sl]
        n = int(np.count_nonzero(block[mask]))
        block[mask] = 0.0
        return n * self.voxel ** 3

    @property
    def removed_volume_m3(self) -> float:
        """Volume cut so far (voxel count times voxel volume)."""
        if self._hardness is None:
            return 0.0  # never touched: nothing removed
        return self.initial_volume_m3 - float(np.count_nonzero(self.hardness)) * self.voxel ** 3


def box_cavity_sdf(lo_m: tuple[float, float, float],
                   hi_m: tuple[float, float, float]) -> Callable[[float, float, float], float]:
    """Signed distance (m, negative inside) of an axis-aligned box cavity."""

    def sdf(x: float, y: float, z: float) -> float:
        q = [max(lo_m[a] - p, p - hi_m[a]) for a, p in enumerate((x, y, z))]
        outside = math.sqrt(sum(max(c, 0.0) ** 2 for c in q))
        return outside + min(max(q), 0.0)

    return sdf


def overcut_m(swept: list[tuple[float, float, float, float]],
              cavity_sdf: Callable[[float, float, float], float]) -> float:
    """How far (m) the swept burr spheres reached outside the planned cavity (0 if inside).

    For a sphere of radius r at c, the farthest point outside a cavity is sdf(c) + r when the
    cavity's surface is locally flat, which is exact for boxes away from edges and conservative
    at their edges.
    """
    worst = 0.0
    for x, y, z, r in swept:
        worst = max(worst, cavity_sdf(x, y, z) + r)
    return worst
