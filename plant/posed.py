"""A contact primitive placed by a rigid transform: p_base = R p_local + origin.

Used for the femur block in an arbitrary pose and for tilted locator pins: the inner primitive
answers in its own frame (where its axis is z and its boxes are axis-aligned) and the normals
come back rotated.  Distances are invariant under the transform, so penetration and clearance
need no change, and neither does the azimuthal curvature of an axisymmetric inner primitive:
its axis of revolution (`plant.contact.Contact`) is rotated with the normal, so the tool solve
gets the geometric stiffness of a tilted socket about the socket's own axis.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import cast

from plant.contact import Contact, Pin, Primitive

Mat3 = tuple[tuple[float, float, float], ...]


def rotation_zyx(rx: float, ry: float, rz: float) -> Mat3:
    """R = Rz(rz) Ry(ry) Rx(rx)."""
    cx, sx, cy, sy, cz, sz = (math.cos(rx), math.sin(rx), math.cos(ry), math.sin(ry),
                              math.cos(rz), math.sin(rz))
    return ((cz * cy, cz * sy * sx - sz * cx, cz * sy * cx + sz * sx),
            (sz * cy, sz * sy * sx + cz * cx, sz * sy * cx - cz * sx),
            (-sy, cy * sx, cy * cx))


def axis_rotation(axis: Sequence[float]) -> Mat3:
    """A rotation taking z to the unit vector `axis` (the shortest turn)."""
    n = math.sqrt(sum(a * a for a in axis))
    ax, ay, az = (a / n for a in axis)
    c = az
    if c > 1.0 - 1e-15:
        return ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    if c < -1.0 + 1e-15:
        return ((1.0, 0.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, -1.0))
    # Rodrigues about k = z x a / |z x a|, angle acos(c)
    kx, ky = -ay, ax
    s = math.sqrt(kx * kx + ky * ky)
    kx, ky = kx / s, ky / s
    v = 1.0 - c
    return ((c + kx * kx * v, kx * ky * v, ky * s),
            (kx * ky * v, c + ky * ky * v, -kx * s),
            (-ky * s, kx * s, c))


def matmul(a: Mat3, b: Mat3) -> Mat3:
    return cast(Mat3, tuple(tuple(sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3))
                            for i in range(3)))  # 3 rows of 3


def apply(r: Mat3, o: Sequence[float], p: Sequence[float]) -> tuple[float, float, float]:
    """R p + o."""
    r0, r1, r2 = r[0], r[1], r[2]
    return (r0[0] * p[0] + r0[1] * p[1] + r0[2] * p[2] + o[0],
            r1[0] * p[0] + r1[1] * p[1] + r1[2] * p[2] + o[1],
            r2[0] * p[0] + r2[1] * p[1] + r2[2] * p[2] + o[2])


class Posed(Primitive):
    """`inner` moved by (rotation, origin); keeps the inner's name and material."""

    def __init__(self, inner: Primitive, rotation: Mat3, origin: Sequence[float]) -> None:
        self.inner = inner
        self.name = inner.name
        self.material = inner.material
        self.r = rotation
        self.o = tuple(float(v) for v in origin)
        x0, y0, z0, x1, y1, z1 = inner.bbox
        corners = [apply(rotation, self.o, (x, y, z)) for x in (x0, x1) for y in (y0, y1)
                   for z in (z0, z1)]
        xs, ys, zs = [c[0] for c in corners], [c[1] for c in corners], [c[2] for c in corners]
        self.bbox = (min(xs), min(ys), min(zs), max(xs), max(ys), max(zs))

    def local(self, x: float, y: float, z: float) -> tuple[float, float, float]:
        """R^T (p - origin)."""
        r = self.r
        dx, dy, dz = x - self.o[0], y - self.o[1], z - self.o[2]
        return (r[0][0] * dx + r[1][0] * dy + r[2][0] * dz,
                r[0][1] * dx + r[1][1] * dy + r[2][1] * dz,
                r[0][2] * dx + r[1][2] * dy + r[2][2] * dz)

    def query(self, x: float, y: float, z: float, r: float) -> list[Contact]:
        lx, ly, lz = self.local(x, y, z)
        out = []
        m = self.r
        for pen, nx, ny, nz, key, kaz, (ux, uy, uz) in self.inner.query(lx, ly, lz, r):
            out.append((pen, m[0][0] * nx + m[0][1] * ny + m[0][2] * nz,
                        m[1][0] * nx + m[1][1] * ny + m[1][2] * nz,
                        m[2][0] * nx + m[2][1] * ny + m[2][2] * nz, key, kaz,
                        (m[0][0] * ux + m[0][1] * uy + m[0][2] * uz,
                         m[1][0] * ux + m[1][1] * uy + m[1][2] * uz,
                         m[2][0] * ux + m[2][1] * uy + m[2][2] * uz)))
        return out

    def clearance(self, x: float, y: float, z: float, r: float) -> float:
        return self.inner.clearance(*self.local(x, y, z), r)

    # locator-pin truth, when the inner primitive is a Pin
    def _pin(self) -> Pin:
        inner = self.inner
        if not isinstance(inner, Pin):
            raise AttributeError(f"{self.name}: a posed {type(inner).__name__}, not a pin")
        return inner

    def axis_point(self) -> tuple[float, float, float]:
        return apply(self.r, self.o, self._pin().axis_point())

    def seat_point(self, ball_radius_m: float) -> tuple[float, float, float]:
        return apply(self.r, self.o, self._pin().seat_point(ball_radius_m))

    def axis(self) -> tuple[float, float, float]:
        """The pin's axis (out of the bone), base frame."""
        return (self.r[0][2], self.r[1][2], self.r[2][2])
