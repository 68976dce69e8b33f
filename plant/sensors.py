"""Sensor physics: the end-effector's compliance, the force sensor's analog outputs, encoders.

May touch: the sensor and encoder configuration, the run's noise generator; it reads the
kinematic quantities and the tool force that `Plant` hands it, never the plant's state itself.

The 6-axis sensor sits on the tool axis at `sensor_offset_m` below W; the tool hangs below it.
Seen at the tool point, the end-effector is a 3x3 compliance: the sensor's translational
compliance, plus its rotational compliance times the lever to the tip, plus the bending and
stretching of the tool shaft.  Sideways it is soft (tens of kN/m), along the axis stiff (MN/m),
so the stiffness a contact sees depends on the direction and on the tool orientation, which is
why the paper's point-of-contact search adapts its step size.
"""

from __future__ import annotations

import math
from typing import cast

import numpy as np

from plant.config import JointSpec, SensorSpec, ToolSpec
from plant.drives import clip
from plant.kinematics import flange_rotation

_NOISE_BLOCK = 512         # force-sensor noise drawn this many 6-samples at a time

Mat3 = tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]


def matmul3(a: Mat3, b: Mat3) -> Mat3:
    """3x3 product of row tuples."""
    return cast(Mat3, tuple(tuple(sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3))
                            for i in range(3)))  # 3 rows of 3


def transpose3(a: Mat3) -> Mat3:
    """Transpose of a 3x3 row-tuple matrix."""
    return ((a[0][0], a[1][0], a[2][0]), (a[0][1], a[1][1], a[2][1]),
            (a[0][2], a[1][2], a[2][2]))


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
    return cast(Mat3, tuple(tuple(rot_part[i][j] + (lin[i] if i == j else 0.0)
                                  for j in range(3)) for i in range(3)))  # 3 rows of 3


class Encoders:
    """The primary (motor shaft) and redundant (output shaft) encoders of the five joints,
    with the joints' zero offsets (a calibration error of the true robot).  A reading is the
    count of whole quadrature edges passed: floor(position * counts per unit)."""

    def __init__(self, joints: tuple[JointSpec, ...], offsets: tuple[float, ...]) -> None:
        self._offset = tuple(offsets)
        self._motor_cpu = [j.motor_counts_per_unit for j in joints]
        self._output_cpu = [j.output_counts_per_unit for j in joints]

    def motor(self, axis: int, motor_q: float) -> int:
        """Primary encoder count of `axis` at motor position motor_q (output units)."""
        return math.floor((motor_q + self._offset[axis]) * self._motor_cpu[axis])

    def output(self, axis: int, q: float) -> int:
        """Redundant encoder count of `axis` at output position q."""
        return math.floor((q + self._offset[axis]) * self._output_cpu[axis])


class ForceSensor:
    """The 6-axis force sensor: the wrench the tool puts on it, and its six analog outputs."""

    def __init__(self, sensor: SensorSpec, mount_rotation_rad: tuple[float, float, float],
                 sensor_offset_m: float, gravity_mps2: float, rng: np.random.Generator) -> None:
        self._r_mount = rotation_xyz(*mount_rotation_rad)
        self._mount_identity = not any(mount_rotation_rad)
        self._offset_m = sensor_offset_m
        self._gravity = gravity_mps2
        self._rng = rng
        self._gain = tuple(float(x) for x in sensor.volts_per_unit)
        self._bias = tuple(float(x) for x in sensor.offset_v)
        self._noise_std = tuple(float(x) for x in sensor.noise_std_v)
        self._sat = sensor.saturation_v
        self._noise: list[float] = []
        self._noise_i = 0

    def wrench(self, g: tuple[float, ...], pitch: float, wrist: tuple[float, float, float],
               tip: tuple[float, float, float], force: tuple[float, float, float],
               tool: ToolSpec) -> tuple[float, ...]:
        """Noise-free wrench the tool exerts on the sensor, sensor frame (N, N m).

        g is the plant's kinematic cache (trig of the joint angles, see `Plant._geom`), wrist
        the point W, tip the true tool point, force everything on the tool point (base frame).
        Quasi-static tool: the external force plus the tool's weight, with the moments of both
        about the sensor origin.
        """
        phi, sf, cf, sp, cp = g[4], g[5], g[6], g[7], g[8]
        if self._mount_identity:
            # the flange rotation R = kinematics.flange_rotation(phi, pitch), from the trig
            r00, r01, r02 = cf * cp, sf, -cf * sp
            r10, r11, r12 = sf * cp, -cf, -sf * sp
            r20, r21, r22 = -sp, 0.0, -cp
        else:
            (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = matmul3(
                flange_rotation(phi, pitch), self._r_mount)
        mt = tool.mass_kg
        fx, fy, fz = force
        wg = -mt * self._gravity
        so = self._offset_m
        # sensor origin: W + R (0, 0, so); the sensor z axis is the flange z axis
        sx = wrist[0] - cf * sp * so
        sy = wrist[1] - sf * sp * so
        sz = wrist[2] - cp * so
        px, py, pz = tip
        lx, ly, lz = px - sx, py - sy, pz - sz
        # lever R (com - (0, 0, so)) of the tool's weight (z not needed: gravity is along z)
        c0, c1, c2 = tool.com_m
        c2 -= so
        cx = cf * cp * c0 + sf * c1 - cf * sp * c2
        cy = sf * cp * c0 - cf * c1 - sf * sp * c2
        mx = ly * fz - lz * fy + cy * wg
        my = lz * fx - lx * fz - cx * wg
        mz = lx * fy - ly * fx
        fz = fz + wg
        # components on the sensor axes (columns of Rs)
        return (r00 * fx + r10 * fy + r20 * fz, r01 * fx + r11 * fy + r21 * fz,
                r02 * fx + r12 * fy + r22 * fz, r00 * mx + r10 * my + r20 * mz,
                r01 * mx + r11 * my + r21 * mz, r02 * mx + r12 * my + r22 * mz)

    def volts(self, wrench: tuple[float, ...]) -> tuple[float, ...]:
        """The six analog outputs: gain * load + offset + noise, clipped at saturation.

        The noise is drawn from the generator in blocks; the sequence of values is the same as
        drawing 6 per call.
        """
        i = self._noise_i
        nz = self._noise
        if i >= len(nz):
            nz = self._noise = self._rng.standard_normal(6 * _NOISE_BLOCK).tolist()
            i = 0
        self._noise_i = i + 6
        sat = self._sat
        gain, bias, std = self._gain, self._bias, self._noise_std
        # a loop over the six channels: compiled, a zip of five sequences is a generic call
        return tuple([clip(wrench[k] * gain[k] + bias[k] + nz[i + k] * std[k], -sat, sat)
                      for k in range(6)])
