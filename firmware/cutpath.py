"""The cut path: burr-centre waypoints that mill a planned cavity, layer by layer.

The plan describes the cavity in the CT (image) frame of the bone; registration gives the rigid
transform from that frame to the robot's base frame (`CtPose`).  The cavity is a box with its
edges and corners rounded by `corner_radius_m`, which must equal the burr's radius: that is the
shape a ball burr mills exactly (the union of balls whose centres fill a box).  The cavity is
open upwards (+z), where the burr enters: `hi_m[2]` is where the cut starts, and should stand a
little above the bone.

Path (CT frame, docs/milling.md "Cut path"): the burr centre stays in the box shrunk by the burr
radius.  Layers are horizontal, equally spaced at most `layer_depth_m` apart, from just below
the cavity's top down to the floor; in each layer the centre rasters straight lines along x,
`stepover_m` at most apart in y, alternating direction (a zig-zag), and the next layer runs the
lines in reverse order.  A layer is entered by a ramp, not a plunge: the burr descends along
the layer's first line from the level above and then cuts that line again at its level.  (A
vertical plunge would meet bone with the burr's dead centre along the arm's stiffest
direction, the worst case for the force loop.)  The path starts `clearance_m` above the
cavity's top, descends through air until the ball stands clear of the top (the centre a burr
radius above it), ramps along the first line down to the top (the ball's lower half is then
below the top, in the bone), and ends `clearance_m` above the top.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

Point = tuple[float, float, float]


@dataclass(frozen=True)
class Cavity:
    """A planned cavity in the CT frame: box lo..hi (m) with edges rounded by corner_radius_m,
    open above hi_m[2] (the walls continue upwards)."""

    lo_m: Point
    hi_m: Point
    corner_radius_m: float

    def __post_init__(self) -> None:
        for a in range(3):
            if self.hi_m[a] - self.lo_m[a] < 2.0 * self.corner_radius_m - 1e-12:
                raise ValueError(f"cavity: extent along axis {a} is smaller than twice the "
                                 f"corner radius {self.corner_radius_m}")
        if not self.corner_radius_m > 0.0:
            raise ValueError("cavity: corner_radius_m must be positive")

    def sdf(self, p: Point) -> float:
        """Signed distance (m) of CT point p from the cavity surface, negative inside.  The
        cavity is open upwards: above `hi_m[2]` its walls go on (the burr enters there)."""
        rc = self.corner_radius_m
        q = [abs(p[a] - 0.5 * (self.lo_m[a] + self.hi_m[a]))
             - (0.5 * (self.hi_m[a] - self.lo_m[a]) - rc) for a in range(2)]
        q.append(self.lo_m[2] + rc - p[2])
        outside = math.sqrt(sum(max(c, 0.0) ** 2 for c in q))
        return outside + min(max(q), 0.0) - rc


@dataclass(frozen=True)
class CtPose:
    """Rigid transform CT -> base: p_base = rotation @ p_ct + translation_m (rows of R)."""

    rotation: tuple[Point, Point, Point] = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    translation_m: Point = (0.0, 0.0, 0.0)

    def apply(self, p: Point) -> Point:
        """The base-frame point of CT point p."""
        r, t = self.rotation, self.translation_m
        return tuple(r[i][0] * p[0] + r[i][1] * p[1] + r[i][2] * p[2] + t[i]
                     for i in range(3))  # type: ignore[return-value]


def _spaced(a: float, b: float, step: float) -> list[float]:
    """Equally spaced values from a to b (both included), at most step apart."""
    n = max(1, math.ceil(abs(b - a) / step - 1e-9))
    return [a + (b - a) * k / n for k in range(n + 1)]


def cut_path(cavity: Cavity, tool_radius_m: float, layer_depth_m: float, stepover_m: float,
             clearance_m: float, finish_allowance_m: float = 0.0,
             finish_stepover_m: float = 0.001) -> tuple[Point, ...]:
    """Burr-centre waypoints (CT frame) milling `cavity` with a ball burr of `tool_radius_m`.

    With `finish_allowance_m` > 0 the layers rough the cavity shrunk by that allowance on the
    walls and the floor; a finishing pass then takes the allowance off, bottom up: the floor
    rastered `finish_stepover_m` apart, then contours around the walls every
    `finish_stepover_m` of depth up to the top.
    """
    r = tool_radius_m
    if abs(cavity.corner_radius_m - r) > 1e-9:
        raise ValueError(f"cavity: corner_radius_m {cavity.corner_radius_m} must equal the "
                         f"burr radius {r} (the shape a ball burr mills)")
    if not (layer_depth_m > 0.0 and 0.0 < stepover_m <= 2.0 * r and clearance_m >= 0.0):
        raise ValueError("layer_depth_m > 0, 0 < stepover_m <= burr diameter, clearance_m >= 0")
    if not (finish_allowance_m >= 0.0 and 0.0 < finish_stepover_m <= 2.0 * r):
        raise ValueError("finish_allowance_m >= 0, 0 < finish_stepover_m <= burr diameter")
    (x0, y0, z0), (x1, y1, _z1) = ([c + r for c in cavity.lo_m], [c - r for c in cavity.hi_m])
    top = cavity.hi_m[2]
    safe = top + clearance_m
    a = finish_allowance_m
    # The roughing box: the centre box shrunk by the allowance (not past its middle).
    ax, ay = min(a, 0.5 * (x1 - x0)), min(a, 0.5 * (y1 - y0))
    az = min(a, top - z0)
    rough = _layers((x0 + ax, y0 + ay, z0 + az), (x1 - ax, y1 - ay), top, layer_depth_m,
                    stepover_m)
    # Down through air until the ball clears the cavity's top, then along the first line
    # (from its far end) to the top: the ball meets the bone a little above the top
    # obliquely, as on every layer's ramp, never by a vertical plunge.
    far = rough[1][0]
    entry = min(safe, top + r)
    path: list[Point] = [(far, rough[0][1], safe), (far, rough[0][1], entry), *rough]
    if a > 0.0:
        # On at the roughed floor to the finish's first line, then the finish.
        path += _finish((x0, y0, z0), (x1, y1), top, finish_stepover_m, path[-1][2])
    path.append((path[-1][0], path[-1][1], safe))
    return _drop_repeats(path)


def _layers(lo: Point, hi: tuple[float, float], top: float, layer_depth_m: float,
            stepover_m: float) -> list[Point]:
    """Zig-zag layers of the centre box lo..hi from `top` down to lo[2], ramped entries."""
    (x0, y0, z0), (x1, y1) = lo, hi
    ys = _spaced(y0, y1, stepover_m) if y1 - y0 > 1e-12 else [y0]
    cur = x0

    def other(x: float) -> float:
        return x1 if x == x0 else x0

    path: list[Point] = [(x0, ys[0], top)]
    order = ys
    for level in _spaced(top, z0, layer_depth_m)[1:]:
        # Ramp down along the layer's first line, then cut that line again at the level.
        path += [(other(cur), order[0], level), (cur, order[0], level)]
        for y in order[1:]:
            path.append((cur, y, level))
            cur = other(cur)
            path.append((cur, y, level))
        order = order[::-1]  # the next layer runs the lines back, from where this one ended
    return path


def _finish(lo: Point, hi: tuple[float, float], top: float, step: float,
            above: float) -> list[Point]:
    """The finishing pass of the centre box lo..hi, from the roughed floor at `above`: the
    floor rastered `step` apart, then wall contours `step` apart in depth from the floor up to
    `top`.  Bottom up, so the burr ends at the top instead of rising through the cavity.

    The floor's first line (along the y1 side) is entered by a ramp from `above` along it; the
    raster ends at the (x0, y0) corner.  Each contour runs around at its level from that corner
    (the x0, y1 and x1 sides) and climbs to the next level along the y0 side, so the y0 wall is
    cut by those ramps, the last of which ends at (x0, y0, top)."""
    (x0, y0, z0), (x1, y1) = lo, hi
    # Listed top down (contours, then the floor from (x0, y0)), then run backwards: the same
    # segments swept bottom up.
    down: list[Point] = [(x0, y0, top)]
    for level in _spaced(top, z0, step)[1:]:
        down += [(x1, y0, level), (x1, y1, level), (x0, y1, level), (x0, y0, level)]
    xs = (x0, x1)
    for k, y in enumerate(_spaced(y0, y1, step) if y1 - y0 > 1e-12 else [y0]):
        down += [(xs[k % 2], y, z0), (xs[1 - k % 2], y, z0)]  # zig-zag from (x0, y0)
    up = _drop_repeats(down[::-1])
    far = up[1]    # the far end of the floor's first line (up[0] -> up[1], the y1 side)
    return [(far[0], far[1], above), *up]


def _drop_repeats(path: list[Point]) -> tuple[Point, ...]:
    """The path without waypoints repeating the one before."""
    out = [path[0]]
    for p in path[1:]:
        if math.dist(p, out[-1]) > 1e-12:
            out.append(p)
    return tuple(out)
