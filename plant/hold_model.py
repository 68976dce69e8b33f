"""The held contact model: the contact law linearised at a converged, sticking tool point.

While a tool rests in contact (a probe held on a surface, a ball in a seat) the full contact
solve of `plant.tool_contact` gives the same answer step after step.  Within `HOLD_RADIUS_M`
of a converged point the contact set cannot change and every contact sticks with margin, so
the force is F(p) = F_e - K (p - p_e) to second order; `hold_model` builds that model and
`solve_held` runs the quasi-static solve on it (the same Newton iteration and tolerance) until
the tool point leaves the radius.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from plant.contact import Candidate, Contact, Material, Primitive
from plant.linalg3 import newton_step

HOLD_RADIUS_M = 1.0e-11   # a converged contact solve is linearised within this radius
_HOLD_RADIUS2 = HOLD_RADIUS_M * HOLD_RADIUS_M
# a contact's record for the truth: (key, penetration m, normal x, y, z, tool point x, y, z,
# normal force N)
ContactRecord = tuple[str, float, float, float, float, float, float, float, float]
# a contact's friction state: (primitive name, normal x, y, z, stick spring extension x, y, z)
Slide = tuple[str, float, float, float, float, float, float]
# a held contact: (key, penetration m, normal x, y, z, normal stiffness N/m, damping s/m)
HeldRecord = tuple[str, float, float, float, float, float, float]


class HeldContact(NamedTuple):
    """The linearised contact law at (x_m, y_m, z_m): force (fx_n, fy_n, fz_n) there and the
    stiffness K (upper triangle k00..k22, N/m), for the candidate list `cands`; `recs` per
    contact: (key, penetration m, normal x, y, z, normal stiffness N/m, damping s/m)."""

    cands: list[Primitive]
    x_m: float
    y_m: float
    z_m: float
    fx_n: float
    fy_n: float
    fz_n: float
    k00: float
    k01: float
    k02: float
    k11: float
    k12: float
    k22: float
    recs: list[HeldRecord]


def hold_model(cands: list[Primitive], slots: list[Candidate],
               contacts: list[tuple[Contact, Material, str]], slide: list[Slide], px: float,
               py: float, pz: float, fx: float, fy: float, fz: float,
               k: tuple[float, ...]) -> HeldContact | None:
    """The contact law linearised at a converged tool point, or None if it may not be.

    Within `HOLD_RADIUS_M` of that point the contact set cannot change (every active
    contact is deeper than twice the radius, every other candidate is farther than its
    clearance bound) and every contact sticks with margin, so the contact force is the
    smooth function F(p) = F_e - K (p - p_e) up to second-order terms: force x curvature
    / rho x radius^2, about 1e-5 N (1e-10 m of tool deflection, a tenth of the Newton
    tolerance) even at the 1e-7 m clamp of the cone's azimuthal curvature.
    """
    rho = HOLD_RADIUS_M
    for slot in slots:
        c2 = slot.c2
        if c2 == 0.0:
            return None               # touching its boundary without a contact
        if c2 > 0.0:
            ax, ay, az = px - slot.x, py - slot.y, pz - slot.z
            if math.sqrt(c2) - math.sqrt(ax * ax + ay * ay + az * az) <= rho:
                return None
    recs: list[HeldRecord] = []
    for ((pen, nx, ny, nz, key, _, _u), mat, _name), sl in zip(contacts, slide, strict=True):
        if pen <= 2.0 * rho:
            return None
        et = math.sqrt(sl[4] * sl[4] + sl[5] * sl[5] + sl[6] * sl[6])
        kt = mat.tangential_n_per_m
        if kt * (et + rho) >= mat.friction * mat.stiffness_n_per_m * (pen - rho):
            return None               # sliding, or near it
        recs.append((key, pen, nx, ny, nz, mat.stiffness_n_per_m, mat.damping_s_per_m))
    k00, k01, k02, k11, k12, k22 = k
    return HeldContact(cands, px, py, pz, fx, fy, fz, k00, k01, k02, k11, k12, k22, recs)


def solve_held(lin: HeldContact, cb: tuple[float, ...], g1: float, ox: float, oy: float,
               oz: float, tol2: float, dx: float, dy: float, dz: float, p0x: float,
               p0y: float, p0z: float, fsx: float, fsy: float, fsz: float, vtx: float,
               vty: float, vtz: float) -> tuple[tuple[float, float, float], list[ContactRecord],
                                                 tuple[float, float, float]] | None:
    """The quasi-static solve (1 + g) d = C (F(p0 + d) + Fs) + g d_old on the held law, from
    the previous deflection (dx, dy, dz); (deflection, contact records, contact force with
    Hunt-Crossley damping) or None once the tool point leaves the hold radius (the caller
    then runs the full solve).  ``cb`` is the compliance C (upper triangle), ``g1`` = 1 + g,
    (ox, oy, oz) = g d_old, Fs the constant loads, (vtx, vty, vtz) the tool point's speed."""
    c00, c01, c02, c11, c12, c22 = cb
    pex, pey, pez, fex, fey, fez = lin.x_m, lin.y_m, lin.z_m, lin.fx_n, lin.fy_n, lin.fz_n
    k00, k01, k02, k11, k12, k22 = lin.k00, lin.k01, lin.k02, lin.k11, lin.k12, lin.k22
    recs0 = lin.recs
    hx, hy, hz = dx, dy, dz
    for _ in range(2):
        ax, ay, az = p0x + hx - pex, p0y + hy - pey, p0z + hz - pez
        if ax * ax + ay * ay + az * az >= _HOLD_RADIUS2:
            break
        fx = fex - (k00 * ax + k01 * ay + k02 * az)
        fy = fey - (k01 * ax + k11 * ay + k12 * az)
        fz = fez - (k02 * ax + k12 * ay + k22 * az)
        tx_, ty_, tz_ = fx + fsx, fy + fsy, fz + fsz
        gx = g1 * hx - (c00 * tx_ + c01 * ty_ + c02 * tz_) - ox
        gy = g1 * hy - (c01 * tx_ + c11 * ty_ + c12 * tz_) - oy
        gz = g1 * hz - (c02 * tx_ + c12 * ty_ + c22 * tz_) - oz
        if gx * gx + gy * gy + gz * gz < tol2:
            px, py, pz = p0x + hx, p0y + hy, p0z + hz
            recs: list[ContactRecord] = []
            for key, pen, nx, ny, nz, kn, damp in recs0:
                pen -= nx * ax + ny * ay + nz * az
                fn = kn * pen
                fd = -fn * damp * (vtx * nx + vty * ny + vtz * nz)
                if fd < -fn:
                    fd = -fn
                fx += fd * nx
                fy += fd * ny
                fz += fd * nz
                recs.append((key, pen, nx, ny, nz, px, py, pz, fn + fd))
            return (hx, hy, hz), recs, (fx, fy, fz)
        # exact for the linear law: the next pass only re-checks the radius
        sx, sy, sz = newton_step(g1, cb, (k00, k01, k02, k11, k12, k22), gx, gy, gz)
        hx, hy, hz = hx + sx, hy + sy, hz + sz
    return None
