"""The PC's nominal kinematic model of the 5-axis SCARA (docs/architecture.md, exactly).

q = (theta1 [rad], theta2 [rad], z [m], roll [rad], pitch [rad]); pose = (x, y, z, yaw, pitch)
with (x, y, z) the tool point in the base frame, yaw = theta1 + theta2 + roll.

    W   = (L1 cos t1 + L2 cos(t1+t2), L1 sin t1 + L2 sin(t1+t2), z - s)  wrist centre
    R   = Rz(yaw) @ Ry(pitch) @ Rx(pi)                                  flange rotation
    tip = W + R @ t                                                      t: tool offset from W

(s: the quill's static droop under its weight, `KinematicParams.z_sag_m`.)
The plant implements the same equations with its true (possibly erroneous) parameters; these
are the drawing values the firmware believes.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

# The configuration dataclass lives apart, interpreted (mypyc compiles this module):
# firmware.kinematics.KinematicParams is the same class.
from firmware.kin_config import KinematicParams

Pose = tuple[float, float, float, float, float]
Joints = tuple[float, float, float, float, float]


class IkError(ValueError):
    """The pose is outside the reachable workspace of the nominal model."""


def _u(pitch: float, t: tuple[float, float, float]) -> tuple[float, float, float]:
    """Ry(pitch) @ Rx(pi) @ t: the tool offset before the yaw rotation."""
    cp, sp = math.cos(pitch), math.sin(pitch)
    tx, ty, tz = t
    # Ry(p) Rx(pi) = [[cp, 0, -sp], [0, -1, 0], [-sp, 0, -cp]]
    return (cp * tx - sp * tz, -ty, -sp * tx - cp * tz)


def rotation(yaw: float, pitch: float) -> np.ndarray:
    """Flange rotation R = Rz(yaw) @ Ry(pitch) @ Rx(pi) (3x3).

    Each entry of the product Rz(yaw) @ [[cp, 0, -sp], [0, -1, 0], [-sp, 0, -cp]] has one
    non-zero term, written out here (every RT tick; numpy's two arrays and product cost
    about 10 us).  The `+ 0.0` is the product's zero terms: it leaves a number as it is and
    turns -0.0 into 0.0, as the matrix product does (tests/test_fw_vec3.py checks the bits)."""
    cy, sy = math.cos(yaw), math.sin(yaw)
    cp, sp = math.cos(pitch), math.sin(pitch)
    return np.array([[cy * cp + 0.0, sy + 0.0, cy * -sp + 0.0],
                     [sy * cp + 0.0, -cy + 0.0, sy * -sp + 0.0],
                     [-sp + 0.0, 0.0, -cp + 0.0]])


def wrist(q: Sequence[float], p: KinematicParams) -> tuple[float, float, float]:
    """Wrist centre W of joint vector q."""
    t1, t2, z = q[0], q[1], q[2]
    return (p.l1_m * math.cos(t1) + p.l2_m * math.cos(t1 + t2),
            p.l1_m * math.sin(t1) + p.l2_m * math.sin(t1 + t2), z - p.z_sag_m)


def fk(q: Sequence[float], p: KinematicParams) -> Pose:
    """Forward kinematics: joints -> (x, y, z, yaw, pitch) of the tool point."""
    wx, wy, wz = wrist(q, p)
    yaw = q[0] + q[1] + q[3]
    pitch = q[4]
    ux, uy, uz = _u(pitch, p.tool_offset_m)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return (wx + cy * ux - sy * uy, wy + sy * ux + cy * uy, wz + uz, yaw, pitch)


def fk_rotation(q: Sequence[float], p: KinematicParams) -> np.ndarray:
    """Flange rotation matrix at joints q (tool axis = third column)."""
    return rotation(q[0] + q[1] + q[3], q[4])


def ik(pose: Sequence[float], p: KinematicParams, q_ref: Sequence[float] | None = None
       ) -> Joints:
    """Inverse kinematics on the configured elbow branch.

    With q_ref, theta1 is taken in the 2*pi branch nearest q_ref (continuity along a path;
    atan2 alone would jump at +-pi).  Raises IkError outside the annulus L1-L2 .. L1+L2.
    """
    x, y, z, yaw, pitch = pose
    ux, uy, uz = _u(pitch, p.tool_offset_m)
    cy, sy = math.cos(yaw), math.sin(yaw)
    wx = x - (cy * ux - sy * uy)
    wy = y - (sy * ux + cy * uy)
    wz = z - uz
    l1, l2 = p.l1_m, p.l2_m
    c2 = (wx * wx + wy * wy - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    if c2 > 1.0 + 1e-12 or c2 < -1.0 - 1e-12:
        raise IkError(f"wrist centre ({wx:.4f}, {wy:.4f}) out of reach")
    c2 = min(1.0, max(-1.0, c2))
    t2 = math.copysign(math.acos(c2), p.elbow if p.elbow != 0 else 1)
    t1 = math.atan2(wy, wx) - math.atan2(l2 * math.sin(t2), l1 + l2 * math.cos(t2))
    if q_ref is not None:
        t1 += 2.0 * math.pi * round((q_ref[0] - t1) / (2.0 * math.pi))
    return (t1, t2, wz + p.z_sag_m, yaw - t1 - t2, pitch)


def jacobian(q: Sequence[float], p: KinematicParams) -> np.ndarray:
    """d(pose)/dq, 5x5, rows x y z yaw pitch, columns theta1 theta2 z roll pitch."""
    t1, t2, _, _, pitch = q
    yaw = q[0] + q[1] + q[3]
    s1, c1 = math.sin(t1), math.cos(t1)
    s12, c12 = math.sin(t1 + t2), math.cos(t1 + t2)
    cy, sy = math.cos(yaw), math.sin(yaw)
    ux, uy, _ = _u(pitch, p.tool_offset_m)
    # d(Rz(yaw) u)/dyaw, the tool offset swinging about the vertical axis.
    dyx, dyy = -sy * ux - cy * uy, cy * ux - sy * uy
    tx, _, tz = p.tool_offset_m
    cp, sp = math.cos(pitch), math.sin(pitch)
    dux, duz = -sp * tx - cp * tz, -cp * tx + sp * tz  # d u / d pitch (uy constant)
    j = np.zeros((5, 5))
    j[0, 0] = -p.l1_m * s1 - p.l2_m * s12 + dyx
    j[1, 0] = p.l1_m * c1 + p.l2_m * c12 + dyy
    j[0, 1] = -p.l2_m * s12 + dyx
    j[1, 1] = p.l2_m * c12 + dyy
    j[2, 2] = 1.0
    j[0, 3], j[1, 3] = dyx, dyy
    j[0, 4], j[1, 4], j[2, 4] = cy * dux, sy * dux, duz
    j[3, 0] = j[3, 1] = j[3, 3] = 1.0
    j[4, 4] = 1.0
    return j
