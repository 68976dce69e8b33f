"""SCARA kinematics in the convention of docs/architecture.md (shared with firmware.kinematics).

q = (theta1 [rad], theta2 [rad], z [m], roll [rad], pitch [rad]).
W = (L1 c1 + L2 c12, L1 s1 + L2 s12, z); yaw phi = t1 + t2 + roll;
R = Rz(phi) @ Ry(pitch) @ Rx(pi); a point t of the flange frame (from W) is at W + R @ t.
Pose = (x, y, z, yaw, pitch) of the tool point; elbow branch +1 means theta2 > 0.

Written in plain floats (no numpy) because the plant calls these in its inner loop, where numpy's
per-call overhead on 3-vectors costs more than the arithmetic.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

Vec3 = tuple[float, float, float]
Mat3 = tuple[Vec3, Vec3, Vec3]


def flange_rotation(yaw_rad: float, pitch_rad: float) -> Mat3:
    """R = Rz(yaw) @ Ry(pitch) @ Rx(pi), rows as tuples."""
    cf, sf = math.cos(yaw_rad), math.sin(yaw_rad)
    cp, sp = math.cos(pitch_rad), math.sin(pitch_rad)
    return ((cf * cp, sf, -cf * sp),
            (sf * cp, -cf, -sf * sp),
            (-sp, 0.0, -cp))


def wrist_centre(q: Sequence[float], l1_m: float, l2_m: float) -> Vec3:
    """W of the joint vector q."""
    t1, t2 = q[0], q[1]
    return (l1_m * math.cos(t1) + l2_m * math.cos(t1 + t2),
            l1_m * math.sin(t1) + l2_m * math.sin(t1 + t2),
            q[2])


def tool_point(q: Sequence[float], l1_m: float, l2_m: float, offset_m: Sequence[float]) -> Vec3:
    """Base-frame position of the flange-frame point `offset_m` (from W)."""
    w = wrist_centre(q, l1_m, l2_m)
    r = flange_rotation(q[0] + q[1] + q[3], q[4])
    tx, ty, tz = offset_m
    return (w[0] + r[0][0] * tx + r[0][1] * ty + r[0][2] * tz,
            w[1] + r[1][0] * tx + r[1][1] * ty + r[1][2] * tz,
            w[2] + r[2][0] * tx + r[2][1] * ty + r[2][2] * tz)


def forward(q: Sequence[float], l1_m: float, l2_m: float,
            offset_m: Sequence[float]) -> tuple[float, float, float, float, float]:
    """Pose (x, y, z, yaw, pitch) of the tool point."""
    p = tool_point(q, l1_m, l2_m, offset_m)
    return (p[0], p[1], p[2], q[0] + q[1] + q[3], q[4])


def inverse(pose: Sequence[float], l1_m: float, l2_m: float, offset_m: Sequence[float],
            elbow: int = 1) -> tuple[float, float, float, float, float]:
    """Joint vector reaching pose (x, y, z, yaw, pitch) on the elbow branch (+1: theta2 > 0).

    Raises ValueError if the wrist centre is out of the annulus |L1 - L2| .. L1 + L2.
    """
    x, y, z, yaw, pitch = pose
    r = flange_rotation(yaw, pitch)
    tx, ty, tz = offset_m
    wx = x - (r[0][0] * tx + r[0][1] * ty + r[0][2] * tz)
    wy = y - (r[1][0] * tx + r[1][1] * ty + r[1][2] * tz)
    wz = z - (r[2][0] * tx + r[2][1] * ty + r[2][2] * tz)
    c2 = (wx * wx + wy * wy - l1_m * l1_m - l2_m * l2_m) / (2.0 * l1_m * l2_m)
    if c2 > 1.0 + 1e-12 or c2 < -1.0 - 1e-12:
        raise ValueError("pose out of reach")
    c2 = max(-1.0, min(1.0, c2))
    t2 = math.acos(c2) * (1.0 if elbow >= 0 else -1.0)
    t1 = math.atan2(wy, wx) - math.atan2(l2_m * math.sin(t2), l1_m + l2_m * c2)
    # Keep theta1 in (-pi, pi]; roll absorbs the difference so yaw is reproduced exactly.
    t1 = math.atan2(math.sin(t1), math.cos(t1))
    return (t1, t2, wz, yaw - t1 - t2, pitch)


def tip_jacobian(q: Sequence[float], l1_m: float, l2_m: float,
                 offset_m: Sequence[float]) -> tuple[tuple[float, ...], ...]:
    """3x5 d(tool point)/dq, rows x, y, z."""
    t1, t2, _, roll, pitch = q[0], q[1], q[2], q[3], q[4]
    s1, c1 = math.sin(t1), math.cos(t1)
    s12, c12 = math.sin(t1 + t2), math.cos(t1 + t2)
    phi = t1 + t2 + roll
    cf, sf = math.cos(phi), math.sin(phi)
    cp, sp = math.cos(pitch), math.sin(pitch)
    tx, ty, tz = offset_m
    # R t (the lever from W), needed for the yaw columns: d(R t)/dphi = e_z x (R t).
    rtx = cf * cp * tx + sf * ty - cf * sp * tz
    rty = sf * cp * tx - cf * ty - sf * sp * tz
    # d(R t)/dpitch = Rz(phi) (dRy/dpitch) Rx(pi) t
    ux = -sp * tx - cp * tz
    uz = -cp * tx + sp * tz
    return ((-l1_m * s1 - l2_m * s12 - rty, -l2_m * s12 - rty, 0.0, -rty, cf * ux),
            (l1_m * c1 + l2_m * c12 + rtx, l2_m * c12 + rtx, 0.0, rtx, sf * ux),
            (0.0, 0.0, 1.0, 0.0, uz))


def pose_jacobian(q: Sequence[float], l1_m: float, l2_m: float,
                  offset_m: Sequence[float]) -> tuple[tuple[float, ...], ...]:
    """5x5 d(x, y, z, yaw, pitch)/dq."""
    jt = tip_jacobian(q, l1_m, l2_m, offset_m)
    return (jt[0], jt[1], jt[2], (1.0, 1.0, 0.0, 1.0, 0.0), (0.0, 0.0, 0.0, 0.0, 1.0))


def scara_inertia(t2_rad: float, m1_kg: float, lc1_m: float, i1_kgm2: float, m2_kg: float,
                  lc2_m: float, i2_kgm2: float, l1_m: float) -> tuple[float, float, float]:
    """(M11, M12, M22) of the planar two-link arm (link inertias about their own COM)."""
    c2 = math.cos(t2_rad)
    m22 = i2_kgm2 + m2_kg * lc2_m * lc2_m
    m12 = m22 + m2_kg * l1_m * lc2_m * c2
    m11 = i1_kgm2 + m1_kg * lc1_m * lc1_m + m22 + m2_kg * (l1_m * l1_m + 2.0 * l1_m * lc2_m * c2)
    return m11, m12, m22
