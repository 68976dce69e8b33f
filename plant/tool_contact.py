"""The tool contact solver: every force on the tool point, and the tool's elastic deflection.

The tool and sensor are light, so they are solved quasi-statically every step: the tool point
sits where the end-effector's elastic force balances the contact forces (a few Newton
iterations on a 3x3 system, exact in one iteration for flat contacts).  The arm therefore sees
at most the series stiffness of the end-effector and the surface, however stiff the surface.
Cutting (`plant.cutting`) is a dashpot in series with the tool compliance.

May touch: its own state (deflection, friction anchors, contact records, the candidate cache,
the linearised hold model, the hand and rig loads) and the workspace's primitives through
their queries.  The rigid tool point, its velocity and the tool orientation come from `Plant`.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from plant import kinematics
from plant.config import PlantConfig, ToolSpec
from plant.contact import Candidate, Contact, Material, Primitive
from plant.cutting import Cutting
from plant.hold_model import (
    HOLD_RADIUS_M,
    ContactRecord,
    HeldContact,
    Slide,
    hold_model,
    solve_held,
)
from plant.linalg3 import newton_step
from plant.sensors import Mat3
from plant.workspace import Workspace

_CLEAR_SAFETY_M = 1.0e-9   # rounding guard on the cached clearance bounds
_ZERO3 = (0.0, 0.0, 0.0)
# friction anchors of one primitive: (normal x, y, z, anchor point) of each stuck contact
Anchors = list[tuple[float, float, float, tuple[float, float, float]]]
_NO_ANCHORS: Anchors = []
_NO_SLOTS: list[Candidate] = []


class CandidateCache(NamedTuple):
    """The contact candidates found at a rigid tool point, valid while that point stays
    within `hold_m` of it (per coordinate) and the workspace keeps `version`."""

    x_m: float
    y_m: float
    z_m: float
    hold_m: float
    version: int
    candidates: list[Primitive]
    cutting: bool
    slots: list[Candidate]   # one per candidate, with its clearance ball


_NO_CANDIDATES = CandidateCache(0.0, 0.0, 0.0, -1.0, -1, [], False, _NO_SLOTS)


class ToolContact:
    """Contacts, cutting, the surgeon's hand and the test rig, acting at the tool point."""

    def __init__(self, cfg: PlantConfig, workspace: Workspace) -> None:
        self.workspace = workspace
        self.cutting = Cutting(cfg)
        self._beta = cfg.sensor.damping_time_s
        self._newton_tol2 = cfg.contact.newton_tol_m ** 2
        self._newton_iterations = cfg.contact.newton_iterations
        self.hand_on = False
        self._hand_target = _ZERO3
        self._hand_k = cfg.hand.stiffness_n_per_m
        self._hand_c = cfg.hand.damping_n_s_per_m
        self._hand_max = cfg.hand.max_force_n
        self.rig = _ZERO3
        self.external_on = False          # hand or rig force acting: never a free step
        self._radius = 0.0
        self._cutter = False
        self._cflange: Mat3 = (_ZERO3, _ZERO3, _ZERO3)
        self._cbase: tuple[float, ...] = (0.0,) * 6   # `_compliance` at `_rcache_key`
        self.reset()

    def reset(self) -> None:
        """At rest, out of contact (a new state of the arm)."""
        self.delta = _ZERO3               # tool-point deflection (m, base frame)
        # Friction anchors per primitive: (normal, anchor point) of each stuck contact.  They
        # are matched to new contacts by normal direction, not by a label, so the two flanks
        # of a cone keep their own anchors when the ball crosses the axis.
        self._anchors: dict[str, Anchors] = {}
        # raw records (key, pen, nx, ny, nz, x, y, z, force); Plant.truth builds ContactInfo
        self.contacts: list[ContactRecord] = []
        self.f_env = _ZERO3               # contacts + cutting, on the tool
        self.f_total = _ZERO3             # everything through the sensor (+ hand, rig)
        self.f_hand = _ZERO3
        self.cutting.reset()
        self._dirty = False               # a non-free step may have left contact state
        self.invalidate()

    def invalidate(self) -> None:
        """Drop every cached result (candidates, held linear model, compliance, cutting
        coefficient): called whenever an input they were derived from changes."""
        self._cache = _NO_CANDIDATES
        self._lin: HeldContact | None = None
        self._rcache_key = (1e9, 1e9)
        self.cutting.invalidate()

    def set_tool(self, tool: ToolSpec, compliance_flange: Mat3) -> None:
        """A tool was mounted: its radius and compliance; the contact state is forgotten."""
        self._radius = tool.radius_m
        self._cutter = tool.cutter
        self._cflange = compliance_flange
        self._anchors = {}
        self.delta = _ZERO3
        self.cutting.node = None
        self._dirty = True
        self.invalidate()

    def set_hand(self, on: bool, target_m: tuple[float, float, float] | None,
                 stiffness_n_per_m: float | None, damping_n_s_per_m: float | None) -> None:
        """Surgeon's hand: a spring-damper pulling the tool point towards target."""
        self.hand_on = bool(on)
        if target_m is not None:
            gx, gy, gz = target_m
            self._hand_target = (float(gx), float(gy), float(gz))
        if stiffness_n_per_m is not None:
            self._hand_k = float(stiffness_n_per_m)
        if damping_n_s_per_m is not None:
            self._hand_c = float(damping_n_s_per_m)
        self.external_on = self.hand_on or bool(self.rig[0] or self.rig[1] or self.rig[2])

    def set_rig(self, force_n: tuple[float, float, float]) -> None:
        """Test rig: a constant force (base frame) on the tool point."""
        fx, fy, fz = force_n
        self.rig = (float(fx), float(fy), float(fz))
        self.external_on = self.hand_on or bool(self.rig[0] or self.rig[1] or self.rig[2])

    def forget(self, name: str) -> None:
        """A primitive was removed: drop its friction anchors."""
        self._anchors = {k: v for k, v in self._anchors.items() if not k.startswith(name)}

    def release(self) -> None:
        """A free step (nothing near, no hand or rig): the tool relaxes, contacts end."""
        if self._dirty:
            if self.contacts or self.delta[0] or self.delta[1] or self.delta[2]:
                self.contacts = []
                self._anchors = {}
                self._lin = None
                self.delta = _ZERO3
                self.f_env = self.f_total = self.f_hand = _ZERO3
                self.cutting.node = None
            self._dirty = False

    # ------------------------------------------------------------------ candidates
    def candidates(self, p0x: float, p0y: float,
                   p0z: float) -> tuple[list[Primitive], bool, float | None]:
        """Contact candidates and bone engagement at the rigid tool point, and the clearance
        (how far the point may move in every coordinate before any candidate can appear;
        None when the answer came from the cache, which promises nothing about that)."""
        cc = self._cache
        ax = p0x - cc.x_m
        ay = p0y - cc.y_m
        az = p0z - cc.z_m
        hl = cc.hold_m
        if (-hl < ax < hl and -hl < ay < hl and -hl < az < hl
                and cc.version == self.workspace.version):
            return cc.candidates, cc.cutting, None   # the same list the query would return
        return self._scan(p0x, p0y, p0z)

    def _scan(self, p0x: float, p0y: float,
              p0z: float) -> tuple[list[Primitive], bool, float]:
        r = self._radius
        ws = self.workspace
        self._lin = None
        cands, clear, hold = ws.scan_hold(p0x, p0y, p0z, r, self._cutter)
        bone = ws.bone
        cutting = False
        if self._cutter and bone is not None:
            cutting, clear, hold = Cutting.reach(bone, p0x, p0y, p0z, r, clear, hold)
        if cands or cutting:
            # The candidate list (and cutting) hold while the rigid tool point stays within
            # `hold` of here (per coordinate); each candidate also gets a slot for the bound
            # below which it cannot touch (`_solve` skips its query while it holds).
            self._cache = CandidateCache(p0x, p0y, p0z, hold - _CLEAR_SAFETY_M, ws.version,
                                         cands, cutting,
                                         [Candidate(p) for p in cands])
        return cands, cutting, clear - _CLEAR_SAFETY_M

    # ------------------------------------------------------------------ forces
    def _compliance(self, phi: float, pitch: float) -> tuple[float, ...]:
        """End-effector compliance at the tool point in the base frame (cached by pose)."""
        key = self._rcache_key
        if abs(phi - key[0]) + abs(pitch - key[1]) < 1e-3:
            return self._cbase
        r = kinematics.flange_rotation(phi, pitch)
        cf = self._cflange
        rc = [[sum(r[i][k] * cf[k][j] for k in range(3)) for j in range(3)] for i in range(3)]
        cb = [[sum(rc[i][k] * r[j][k] for k in range(3)) for j in range(3)] for i in range(3)]
        self._cbase = (cb[0][0], cb[0][1], cb[0][2], cb[1][1], cb[1][2], cb[2][2])
        self._rcache_key = (phi, pitch)
        return self._cbase

    def forces(self, h: float, cands: list[Primitive], cutting: bool, rpm: float, phi: float,
               pitch: float, p0x: float, p0y: float, p0z: float, vtx: float, vty: float,
               vtz: float) -> tuple[float, float, float]:
        """All forces on the tool point (base frame): contacts, cutting, hand, rig.

        Also updates the tool deflection, friction anchors and contact records.
        """
        self._dirty = True
        cb = self._compliance(phi, pitch)
        # Constant-in-the-solve loads: rig, hand (evaluated at the previous tip) and cutting.
        fcx, fcy, fcz = self.rig
        if self.hand_on:
            d = self.delta                 # the tip at the end of the previous step
            tx, ty, tz = p0x + d[0], p0y + d[1], p0z + d[2]
            gx, gy, gz = self._hand_target
            hx = self._hand_k * (gx - tx) - self._hand_c * vtx
            hy = self._hand_k * (gy - ty) - self._hand_c * vty
            hz = self._hand_k * (gz - tz) - self._hand_c * vtz
            mag = math.sqrt(hx * hx + hy * hy + hz * hz)
            if mag > self._hand_max:
                s = self._hand_max / mag
                hx, hy, hz = hx * s, hy * s, hz * s
            self.f_hand = (hx, hy, hz)
            fcx, fcy, fcz = fcx + hx, fcy + hy, fcz + hz
        elif self.f_hand[0] or self.f_hand[1] or self.f_hand[2]:
            self.f_hand = _ZERO3
        kx = ky = kz = 0.0
        if cutting:
            bone = self.workspace.bone
            assert bone is not None  # `_scan` finds cutting only with a bone
            kx, ky, kz = self.cutting.force(bone, self._radius, rpm, h, p0x, p0y, p0z, vtx,
                                            vty, vtz, cb)
        return self._solve(h, cands, cutting, cb, p0x, p0y, p0z, vtx, vty, vtz,
                           fcx, fcy, fcz, kx, ky, kz)

    def _solve(self, h: float, cands: list[Primitive], cutting: bool, cb: tuple[float, ...],
               p0x: float, p0y: float, p0z: float, vtx: float, vty: float, vtz: float,
               fcx: float, fcy: float, fcz: float, kx: float, ky: float,
               kz: float) -> tuple[float, float, float]:
        """Penalty contacts, quasi-static tool: solve  d = C (F(p0 + d) + Fc + Fk)  for the
        deflection d, with the constant loads Fc (rig, hand) and Fk (cutting)."""
        c00, c01, c02, c11, c12, c22 = cb
        fsx, fsy, fsz = fcx + kx, fcy + ky, fcz + kz
        r = self._radius
        dx, dy, dz = self.delta
        # Structural damping of sensor + tool, stiffness-proportional (D = beta K): with
        # implicit Euler the balance K d + D (d - d_old)/h = F becomes
        # (1 + g) d = C F + g d_old,  g = beta / h.
        gam = self._beta / h
        ox, oy, oz = gam * dx, gam * dy, gam * dz
        g1 = 1.0 + gam
        tol2 = self._newton_tol2
        lin = self._lin
        if lin is not None and lin.cands is cands and not cutting:
            held = solve_held(lin, cb, g1, ox, oy, oz, tol2, dx, dy, dz, p0x, p0y, p0z,
                              fsx, fsy, fsz, vtx, vty, vtz)
            if held is not None:
                self.delta, self.contacts, f_env = held
                self.f_env = f_env
                self.f_total = ftot = (f_env[0] + fcx, f_env[1] + fcy, f_env[2] + fcz)
                return ftot
        anchors = self._anchors
        # one slot per candidate: [primitive, point, squared clearance there]; a candidate
        # whose query came back empty is not asked again while the tool point stays inside
        # that ball (its query would return nothing: bit-identical to asking)
        slots = self._cache.slots if cands else _NO_SLOTS
        contacts: list[tuple[Contact, Material, str]] = []
        slide: list[Slide] = []
        fx = fy = fz = 0.0
        niter = self._newton_iterations
        it = 0
        conv = False
        while True:
            it += 1
            px, py, pz = p0x + dx, p0y + dy, p0z + dz
            contacts = []
            for slot in slots:
                c2 = slot.c2
                if c2 > 0.0:
                    ax, ay, az = px - slot.x, py - slot.y, pz - slot.z
                    if ax * ax + ay * ay + az * az < c2:
                        continue
                prim = slot.prim
                found = prim.query(px, py, pz, r)
                if found:
                    slot.c2 = -1.0
                    mat = prim.material
                    name = prim.name
                    for cinfo in found:
                        contacts.append((cinfo, mat, name))
                else:
                    c = prim.clearance(px, py, pz, r) * (1.0 - 1e-9) - 1e-12
                    slot.x, slot.y, slot.z, slot.c2 = px, py, pz, c * c if c > 0.0 else 0.0
            fx = fy = fz = 0.0
            k00 = k01 = k02 = k11 = k12 = k22 = 0.0
            slide = []
            for (pen, nx, ny, nz, _key, kaz, (ux, uy, uz)), mat, mat_key in contacts:
                kn = mat.stiffness_n_per_m
                fn = kn * pen
                fx += fn * nx
                fy += fn * ny
                fz += fn * nz
                kx_ = kn * nx
                k00 += kx_ * nx
                k01 += kx_ * ny
                k02 += kx_ * nz
                ky_ = kn * ny
                k11 += ky_ * ny
                k12 += ky_ * nz
                k22 += kn * nz * nz
                if kaz:
                    # Geometric stiffness of a normal that turns with the azimuth about the
                    # solid's axis u (d F / d p = fn * kaz * a a^T, a = u x n normalised;
                    # for u = z the products below are the vertical case's, bit for bit).
                    ax_, ay_, az_ = uy * nz - uz * ny, uz * nx - ux * nz, ux * ny - uy * nx
                    hn = ax_ * ax_ + ay_ * ay_ + az_ * az_
                    if hn > 1e-18:
                        kg = -fn * kaz / hn
                        kgx, kgy = kg * ax_, kg * ay_
                        k00 += kgx * ax_
                        k01 += kgy * ax_
                        k02 += kgx * az_
                        k11 += kgy * ay_
                        k12 += kgy * az_
                        k22 += kg * az_ * az_
                a: tuple[float, float, float] | None = None
                best = 0.7       # normals within ~45 degrees are the same contact
                for anx, any_, anz, apt in anchors.get(mat_key, _NO_ANCHORS):
                    dot = anx * nx + any_ * ny + anz * nz
                    if dot > best:
                        best, a = dot, apt
                if a is None:
                    ex = ey = ez = 0.0
                else:
                    ex, ey, ez = px - a[0], py - a[1], pz - a[2]
                    en = ex * nx + ey * ny + ez * nz
                    ex, ey, ez = ex - en * nx, ey - en * ny, ez - en * nz
                kt = mat.tangential_n_per_m
                et = math.sqrt(ex * ex + ey * ey + ez * ez)
                cap = mat.friction * fn
                s = 1.0
                if kt * et > cap:
                    s = cap / (kt * et)    # sliding: the anchor is dragged along
                kts = kt * s
                fx -= kts * ex
                fy -= kts * ey
                fz -= kts * ez
                # tangent stiffness kts * (I - n n^T)
                k00 += kts * (1.0 - nx * nx)
                k11 += kts * (1.0 - ny * ny)
                k22 += kts * (1.0 - nz * nz)
                k01 -= kts * nx * ny
                k02 -= kts * nx * nz
                k12 -= kts * ny * nz
                slide.append((mat_key, nx, ny, nz, ex * s, ey * s, ez * s))
            tx_, ty_, tz_ = fx + fsx, fy + fsy, fz + fsz
            gx = g1 * dx - (c00 * tx_ + c01 * ty_ + c02 * tz_) - ox
            gy = g1 * dy - (c01 * tx_ + c11 * ty_ + c12 * tz_) - oy
            gz = g1 * dz - (c02 * tx_ + c12 * ty_ + c22 * tz_) - oz
            if gx * gx + gy * gy + gz * gz < tol2:
                conv = True
                break
            sx, sy, sz = newton_step(g1, cb, (k00, k01, k02, k11, k12, k22), gx, gy, gz)
            dx, dy, dz = dx + sx, dy + sy, dz + sz
            if it >= niter:
                break
        # friction anchors of the last evaluation (at px, py, pz)
        new_anchors: dict[str, Anchors] = {}
        for mat_key, nx, ny, nz, ex, ey, ez in slide:
            new_anchors.setdefault(mat_key, []).append(
                (nx, ny, nz, (px - ex, py - ey, pz - ez)))
        self.delta = (dx, dy, dz)
        self._anchors = new_anchors
        self._lin = None
        # (not while moving: the next step would leave the radius anyway)
        if (conv and contacts and not cutting
                and (vtx * vtx + vty * vty + vtz * vtz) * h * h < HOLD_RADIUS_M ** 2):
            self._lin = hold_model(cands, slots, contacts, slide, px, py, pz, fx, fy, fz,
                                   (k00, k01, k02, k11, k12, k22))
        # Hunt-Crossley damping on the approach speed of the (rigid) tool point: passive, and
        # zero at zero penetration so there is no force jump at impact.
        recs: list[ContactRecord] = []
        for (pen, nx, ny, nz, key, _, _u), mat, _name in contacts:
            fn = mat.stiffness_n_per_m * pen
            vin = -(vtx * nx + vty * ny + vtz * nz)
            fd = fn * mat.damping_s_per_m * vin
            if fd < -fn:
                fd = -fn
            fx += fd * nx
            fy += fd * ny
            fz += fd * nz
            recs.append((key, pen, nx, ny, nz, p0x + dx, p0y + dy, p0z + dz, fn + fd))
        self.contacts = recs
        ex_, ey_, ez_ = fx + kx, fy + ky, fz + kz
        self.f_env = (ex_, ey_, ez_)
        self.f_total = (ex_ + fcx, ey_ + fcy, ez_ + fcz)
        return self.f_total
