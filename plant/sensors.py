"""Sensor physics: the end-effector's compliance, the force sensor's analog outputs, encoders.

The 6-axis sensor sits on the tool axis at `sensor_offset_m` below W; the tool hangs below it.
Seen at the tool point, the end-effector is a 3x3 compliance: the sensor's translational
compliance, plus its rotational compliance times the lever to the tip, plus the bending and
stretching of the tool shaft.  Sideways it is soft (tens of kN/m), along the axis stiff (MN/m),
so the stiffness a contact sees depends on the direction and on the tool orientation, which is
why the paper's point-of-contact search adapts its step size.
"""

from __future__ import annotations

import math

from plant.config import SensorSpec, ToolSpec

Mat3 = tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]


def matmul3(a: Mat3, b: Mat3) -> Mat3:
    """3x3 product of row tuples."""
    return tuple(tuple(sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3))
                 for i in range(3))  # type: ignore[return-value]


def transpose3(a: Mat3) -> Mat3:
    """Transpose of a 3x3 row-tuple matrix."""
    return tuple(tuple(a[j][i] for j in range(3)) for i in range(3))  # type: ignore[return-value]


def rotation_xyz(rx: float, ry: float, rz: float) -> Mat3:
    """Rz(rz) @ Ry(ry) @ Rx(rx): small mounting errors of the sensor on the flange."""
    cx, sx, cy, sy, cz, sz = (math.cos(rx), math.sin(rx), math.cos(ry), math.sin(ry),
                              math.cos(rz), math.sin(rz))
    rxm = ((1.0, 0.0, 0.0), (0.0, cx, -sx), (0.0, sx, cx))
    rym = ((cy, 0.0, sy), (0.0, 1.0, 0.0), (-sy, 0.0, cy))
    rzm = ((cz, -sz, 0.0), (sz, cz, 0.0), (0.0, 0.0, 1.0))
    return matmul3(rzm, matmul3(rym, rxm))


def tool_compliance_flange(tool: ToolSpec, sensor: SensorSpec, sensor_offset_m: float,
                           offset_m: tuple[float, float, float]) -> Mat3:
    """Compliance (m/N) at the tool point, flange frame, for a force applied there."""
    kx, ky, kz, krx, kry, krz = sensor.stiffness
    rx, ry, rz = offset_m[0], offset_m[1], offset_m[2] - sensor_offset_m
    s = ((0.0, -rz, ry), (rz, 0.0, -rx), (-ry, rx, 0.0))       # [r]x, moment = s @ F
    crot = ((1.0 / krx, 0.0, 0.0), (0.0, 1.0 / kry, 0.0), (0.0, 0.0, 1.0 / krz))
    rot_part = matmul3(transpose3(s), matmul3(crot, s))       # tip motion from sensor tilt
    i_m4 = math.pi * tool.shaft_diameter_m ** 4 / 64.0
    area_m2 = math.pi * tool.shaft_diameter_m ** 2 / 4.0
    bend = tool.shaft_length_m ** 3 / (3.0 * tool.youngs_modulus_pa * i_m4)  # cantilever
    axial = tool.shaft_length_m / (tool.youngs_modulus_pa * area_m2)
    lin = (1.0 / kx + bend, 1.0 / ky + bend, 1.0 / kz + axial)
    return tuple(tuple(rot_part[i][j] + (lin[i] if i == j else 0.0) for j in range(3))
                 for i in range(3))  # type: ignore[return-value]


def encoder_counts(position: float, counts_per_unit: float) -> int:
    """Incremental encoder reading: the count of whole quadrature edges passed (floor)."""
    return math.floor(position * counts_per_unit)
