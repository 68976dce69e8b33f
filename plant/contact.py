"""Contact primitives: geometry queries of a tool sphere against rigid solids.

Each primitive answers `query(x, y, z, r)` for a sphere of radius r centred at (x, y, z) with a
list of contacts `(penetration_m, nx, ny, nz, key, curvature, axis)` (`Contact`): penetration
> 0 means overlap, n is the unit surface normal pointing out of the solid (the direction the
solid pushes the sphere), key names the contact (for its friction anchor).  Queries are cheap
and allocation-light: each primitive has an axis-aligned bounding box and the environment skips
it unless the sphere is inside the box.

Material numbers (penalty stiffness, friction, Hunt-Crossley damping) live on the primitive so
that a retractor can be soft and a titanium pin stiff.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

INF = float("inf")
# (penetration, nx, ny, nz, key, azimuthal curvature, axis): the curvature is d n / d s along
# the direction a = u x n / |u x n| perpendicular to n and to the solid's axis of revolution u
# (the last entry, unit, base frame; Z_AXIS for an unmoved solid), non-zero for solids of
# revolution, where it is n_rho / rho: there d n / d s = (n_rho / rho) a.  Near a socket's
# axis it is large, and the tool solve needs it as a stiffness (-f_n kappa a a^T).
Vec3 = tuple[float, float, float]
Contact = tuple[float, float, float, float, str, float, Vec3]
Z_AXIS: Vec3 = (0.0, 0.0, 1.0)


def _near_contact(inside: bool, d2: float, dr: float, dh: float, r: float, ex: float,
                  ey: float, rho: float, key: str) -> Contact | None:
    """The contact of a sphere (radius r) with the near side of an axisymmetric surface, from
    the closest surface point at (dr, dh) in the meridian plane, squared distance d2; None if
    the sphere does not touch it.  (ex, ey) is the meridian's horizontal direction."""
    d = math.sqrt(d2)
    if not (inside or d < r):
        return None
    if d > 1e-15:
        sgn = -1.0 if inside else 1.0
        nr, nh = sgn * dr / d, sgn * dh / d
    else:
        nr, nh = 0.0, 1.0
    pen = r + d if inside else r - d
    return (pen, nr * ex, nr * ey, nh, key, nr / max(rho, 1e-7), Z_AXIS)


@dataclass
class Material:
    """Penalty contact law of a primitive's surface."""

    stiffness_n_per_m: float = 1.0e6
    tangential_n_per_m: float = 5.0e5   # stick spring of the regularised Coulomb friction
    friction: float = 0.3
    damping_s_per_m: float = 5.0        # Hunt-Crossley: F_n = k pen (1 + d * approach speed)


class Primitive:
    """Base class: a named rigid solid with a bounding box and a material."""

    name: str
    material: Material
    bbox: tuple[float, float, float, float, float, float]  # xmin, ymin, zmin, xmax, ymax, zmax

    def query(self, x: float, y: float, z: float, r: float) -> list[Contact]:
        """Contacts of the sphere (centre, radius) with this solid (empty if none)."""
        raise NotImplementedError

    def clearance(self, x: float, y: float, z: float, r: float) -> float:
        """A lower bound on how far the sphere centre may move (in any direction) before
        `query` can report a contact; 0.0 when touching (or when a primitive cannot tell).
        The plant skips the queries of candidates that cannot touch within it."""
        return 0.0

    def signed_distance(self, x: float, y: float, z: float) -> float:
        """Signed distance of a point to the surface (negative inside)."""
        c = self.query(x, y, z, 0.0)
        return -c[0][0] if c else INF


class Candidate:
    """A contact candidate of the tool solve and the ball in which it cannot touch: while the
    sphere centre stays closer than sqrt(c2) to (x, y, z), `prim.query` returns nothing
    (c2 < 0: no such ball known; 0.0: touching its boundary without a contact)."""

    def __init__(self, prim: Primitive) -> None:
        self.prim = prim
        self.x = 0.0
        self.y = 0.0
        self.z = 0.0
        self.c2 = -1.0


class Plane(Primitive):
    """Half-space {p : n . (p - point) <= 0}: the solid lies below the plane along n."""

    def __init__(self, name: str, point_m: tuple[float, float, float],
                 normal: tuple[float, float, float], material: Material | None = None) -> None:
        nrm = math.sqrt(sum(c * c for c in normal))
        self.name = name
        self.nx, self.ny, self.nz = (c / nrm for c in normal)
        self.d = self.nx * point_m[0] + self.ny * point_m[1] + self.nz * point_m[2]
        self.material = material or Material()
        self.bbox = (-INF, -INF, -INF, INF, INF, INF)
        self._key = name

    def query(self, x: float, y: float, z: float, r: float) -> list[Contact]:
        pen = r - (self.nx * x + self.ny * y + self.nz * z - self.d)
        if pen <= 0.0:
            return []
        return [(pen, self.nx, self.ny, self.nz, self._key, 0.0, Z_AXIS)]

    def clearance(self, x: float, y: float, z: float, r: float) -> float:
        """How far the sphere centre may move (any direction) before touching (0: touching)."""
        c = self.nx * x + self.ny * y + self.nz * z - self.d - r
        return c if c > 0.0 else 0.0


class Box(Primitive):
    """Axis-aligned box solid."""

    def __init__(self, name: str, lo_m: tuple[float, float, float],
                 hi_m: tuple[float, float, float], material: Material | None = None) -> None:
        self.name = name
        self.lo = lo_m
        self.hi = hi_m
        self.material = material or Material()
        self.bbox = (*lo_m, *hi_m)
        self._key = name

    def query(self, x: float, y: float, z: float, r: float) -> list[Contact]:
        lx, ly, lz = self.lo
        hx, hy, hz = self.hi
        cx = lx if x < lx else (hx if x > hx else x)
        cy = ly if y < ly else (hy if y > hy else y)
        cz = lz if z < lz else (hz if z > hz else z)
        dx, dy, dz = x - cx, y - cy, z - cz
        d2 = dx * dx + dy * dy + dz * dz
        if d2 > 0.0:
            if d2 >= r * r:
                return []
            d = math.sqrt(d2)
            return [(r - d, dx / d, dy / d, dz / d, self._key, 0.0, Z_AXIS)]
        # Centre inside: push out through the nearest face.
        faces = ((x - lx, -1.0, 0.0, 0.0), (hx - x, 1.0, 0.0, 0.0),
                 (y - ly, 0.0, -1.0, 0.0), (hy - y, 0.0, 1.0, 0.0),
                 (z - lz, 0.0, 0.0, -1.0), (hz - z, 0.0, 0.0, 1.0))
        dmin, nx, ny, nz = min(faces)
        return [(r + dmin, nx, ny, nz, self._key, 0.0, Z_AXIS)]

    def clearance(self, x: float, y: float, z: float, r: float) -> float:
        """How far the sphere centre may move (any direction) before touching (0: touching)."""
        lx, ly, lz = self.lo
        hx, hy, hz = self.hi
        dx = lx - x if x < lx else (x - hx if x > hx else 0.0)
        dy = ly - y if y < ly else (y - hy if y > hy else 0.0)
        dz = lz - z if z < lz else (z - hz if z > hz else 0.0)
        c = math.sqrt(dx * dx + dy * dy + dz * dz) - r
        return c if c > 0.0 else 0.0


class _Axisymmetric(Primitive):
    """A solid of revolution about a vertical axis through (cx, cy), profile in (rho, h).

    h is the height above `z0`.  The profile is a list of boundary segments in the (rho >= 0, h)
    half-plane plus an inside test.  Concave segments (a socket's cone) are also tested with the
    centre mirrored across the axis, so a ball sitting in a cone touches both flanks of the
    meridian section, which is what centres it (a single closest point would chatter across
    the axis).
    """

    segments: list[tuple[float, float, float, float, bool]]  # (r0, h0, r1, h1, concave)

    def __init__(self, name: str, cx: float, cy: float, z0: float, rmax: float, hmin: float,
                 hmax: float, material: Material | None) -> None:
        self.name = name
        self.cx, self.cy, self.z0 = cx, cy, z0
        self.material = material or Material()
        self.bbox = (cx - rmax, cy - rmax, z0 + hmin, cx + rmax, cy + rmax, z0 + hmax)
        self._keys = (name + ":near", name + ":far")

    def _inside(self, rho: float, h: float) -> bool:
        raise NotImplementedError

    def _closest(self, rho: float, h: float, concave_only: bool) -> tuple[float, float, float]:
        """(distance^2, dr, dh) from (rho, h) to the nearest segment point (d = p - closest)."""
        best = (INF, 0.0, 0.0)
        for r0, h0, r1, h1, concave in self.segments:
            if concave_only and not concave:
                continue
            ex, ey = r1 - r0, h1 - h0
            t = ((rho - r0) * ex + (h - h0) * ey) / (ex * ex + ey * ey)
            if concave_only and not 0.0 < t < 1.0:
                continue  # the mirrored flank only counts on its open span
            t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
            dr, dh = rho - (r0 + t * ex), h - (h0 + t * ey)
            d2 = dr * dr + dh * dh
            if d2 < best[0]:
                best = (d2, dr, dh)
        return best

    def clearance(self, x: float, y: float, z: float, r: float) -> float:
        """How far the sphere centre may move before touching: the distance of its meridian
        point (rho, h) to the profile, and of the mirrored point (-rho, h) to the concave
        segments, minus r (the map to (+-rho, h) does not stretch distances)."""
        ux, uy = x - self.cx, y - self.cy
        rho = math.sqrt(ux * ux + uy * uy)
        h = z - self.z0
        if self._inside(rho, h):
            return 0.0
        best = self._closest(rho, h, False)[0]
        for r0, h0, r1, h1, concave in self.segments:
            if concave:
                ex, ey = r1 - r0, h1 - h0
                t = ((-rho - r0) * ex + (h - h0) * ey) / (ex * ex + ey * ey)
                t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
                dr, dh = -rho - (r0 + t * ex), h - (h0 + t * ey)
                d2 = dr * dr + dh * dh
                if d2 < best:
                    best = d2
        c = math.sqrt(best) - r
        return c if c > 0.0 else 0.0

    def query(self, x: float, y: float, z: float, r: float) -> list[Contact]:
        ux, uy = x - self.cx, y - self.cy
        rho = math.sqrt(ux * ux + uy * uy)
        h = z - self.z0
        if rho > 1e-12:
            ex, ey = ux / rho, uy / rho
        else:
            ex, ey = 1.0, 0.0   # on the axis: any meridian, the two flanks cancel
        out: list[Contact] = []
        inside = self._inside(rho, h)
        d2, dr, dh = self._closest(rho, h, False)
        near = _near_contact(inside, d2, dr, dh, r, ex, ey, rho, self._keys[0])
        if near is not None:
            out.append(near)
        # Far flank of a concave feature (the centre mirrored to -rho).
        d2m, drm, dhm = self._closest(-rho, h, True)
        if d2m < r * r and not inside:
            dm = math.sqrt(d2m)
            if dm > 1e-15:
                nr, nh = drm / dm, dhm / dm
                # nr is along +rho of the mirrored point, i.e. along -e of the real one.
                out.append((r - dm, -nr * ex, -nr * ey, nh, self._keys[1],
                            -nr / max(rho, 1e-7), Z_AXIS))
        return out


class Cylinder(_Axisymmetric):
    """Vertical capped cylinder from z0 to z0 + height (calibration post, obstacles)."""

    def __init__(self, name: str, centre_xy_m: tuple[float, float], z0_m: float,
                 radius_m: float, height_m: float, material: Material | None = None) -> None:
        super().__init__(name, centre_xy_m[0], centre_xy_m[1], z0_m, radius_m, 0.0, height_m,
                         material)
        self.radius, self.height = radius_m, height_m
        self.segments = [(0.0, height_m, radius_m, height_m, False),
                         (radius_m, height_m, radius_m, 0.0, False),
                         (radius_m, 0.0, 0.0, 0.0, False)]

    def _inside(self, rho: float, h: float) -> bool:
        return rho <= self.radius and 0.0 <= h <= self.height


class Pin(_Axisymmetric):
    """Locator pin: a cylinder whose head (top at z0) carries a hex socket modelled as a cone.

    The cone has top radius `socket_radius_m` and half-angle `half_angle_rad` (from the axis).
    A ball of radius r > socket radius seats on the cone at centre height
    r / sin(half_angle) - socket_radius / tan(half_angle) above the head.
    """

    def __init__(self, name: str, centre_xy_m: tuple[float, float], top_z_m: float,
                 radius_m: float, length_m: float, socket_radius_m: float,
                 half_angle_rad: float, material: Material | None = None) -> None:
        super().__init__(name, centre_xy_m[0], centre_xy_m[1], top_z_m, radius_m, -length_m, 0.0,
                         material)
        self.radius, self.length = radius_m, length_m
        self.socket_radius = socket_radius_m
        self.half_angle = half_angle_rad
        self.depth = socket_radius_m / math.tan(half_angle_rad)
        self.segments = [(0.0, -self.depth, socket_radius_m, 0.0, True),
                         (socket_radius_m, 0.0, radius_m, 0.0, False),
                         (radius_m, 0.0, radius_m, -length_m, False),
                         (radius_m, -length_m, 0.0, -length_m, False)]

    def _inside(self, rho: float, h: float) -> bool:
        if rho > self.radius or h > 0.0 or h < -self.length:
            return False
        if rho < self.socket_radius and h > -self.depth + rho * self.depth / self.socket_radius:
            return False   # in the socket's cone
        return True

    def seat_height(self, ball_radius_m: float) -> float:
        """Height above the head of the centre of a ball of that radius seated in the cone."""
        return ball_radius_m / math.sin(self.half_angle) - self.depth

    def axis_point(self) -> tuple[float, float, float]:
        """Centre of the socket's mouth (on the axis, in the head plane)."""
        return (self.cx, self.cy, self.z0)

    def seat_point(self, ball_radius_m: float) -> tuple[float, float, float]:
        """Centre of a ball of that radius seated in the socket."""
        return (self.cx, self.cy, self.z0 + self.seat_height(ball_radius_m))

    def axis(self) -> tuple[float, float, float]:
        """The pin's axis (out of the bone)."""
        return (0.0, 0.0, 1.0)
