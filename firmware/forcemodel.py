"""The PC's model of its wrist force sensor: bias (tare) and gravity compensation of the tool.

The Safety Processor publishes the sensor's wrench as it measures it (sensor frame, offsets
and the tool's own weight included).  The PC subtracts

    w_comp = w_raw - b - g(R)                                  (6-vectors, sensor frame)
    g(R)   = [ m * gs ;  c x (m * gs) ],   gs = R^T (0, 0, -g)

where b is the bias (offsets), m the tool's mass, c its centre of mass in the sensor frame and
R the sensor's rotation in the base frame (the flange rotation of the PC's nominal
kinematics).  `identify` finds b, m and m*c by linear least squares from raw wrenches taken at
rest in free space at a few orientations; `tare` re-estimates b alone at one orientation.

With the SCARA's wrist only the pitch tilts the tool against gravity (yaw turns about the
vertical), so gs stays in the sensor's x-z plane: the fit needs at least three distinct pitches
(two for the forces, three for the moment about the sensor's y axis).

Plain Python and numpy: no HAL access here; the verbs that collect the samples live in
`firmware.forceverbs`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from firmware.vec3 import cross

Wrench = tuple[float, float, float, float, float, float]
ZERO6: Wrench = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class ForceConfig:
    """The PC's force-sensing configuration (nominal drawing values until identified).

    `bias` (N, N m), `tool_mass_kg` and `tool_com_m` (sensor frame, m) are the starting model;
    the `identify_tool` and `tare` verbs replace them at run time.  `sensor_offset_m` is the
    sensor origin on the flange z axis from the wrist centre W (drawing), `probe_radius_m`
    the ball probe's radius (drawing), used to turn ball-centre contacts into surface points.
    """

    bias: tuple[float, ...] = ZERO6
    tool_mass_kg: float = 0.0
    tool_com_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gravity_mps2: float = 9.81
    sensor_offset_m: float = 0.05
    probe_radius_m: float = 0.0015

    def __post_init__(self) -> None:
        if len(self.bias) != 6:
            raise ValueError("force.bias: 6 values (Fx Fy Fz Mx My Mz)")
        if len(self.tool_com_m) != 3:
            raise ValueError("force.tool_com_m: 3 values")
        if self.tool_mass_kg < 0.0:
            raise ValueError(f"force.tool_mass_kg: must be >= 0, got {self.tool_mass_kg}")
        if not self.gravity_mps2 > 0.0:
            raise ValueError("force.gravity_mps2: must be > 0")
        if self.probe_radius_m < 0.0:
            raise ValueError("force.probe_radius_m: must be >= 0")


@dataclass(frozen=True)
class ForceModel:
    """Bias and tool gravity: what `compensate` subtracts from a raw sensor wrench."""

    bias: tuple[float, ...] = ZERO6
    mass_kg: float = 0.0
    com_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gravity_mps2: float = 9.81
    residual_n: float = 0.0  # RMS force residual of the fit that produced it (0 = not fitted)

    @classmethod
    def from_config(cls, cfg: ForceConfig) -> ForceModel:
        return cls(tuple(cfg.bias), cfg.tool_mass_kg, tuple(cfg.tool_com_m), cfg.gravity_mps2)

    def gravity_wrench(self, r: np.ndarray) -> Wrench:
        """The tool's weight as the sensor measures it, sensor frame (N, N m).

        Every RT tick: plain floats, the same operations as numpy's on arrays (the mass times
        gravity on the sensor's axes, then c x f)."""
        gx, gy, gz = _gravity_in_sensor(r, self.gravity_mps2)
        mass = self.mass_kg
        f = (mass * gx, mass * gy, mass * gz)
        m = cross(self.com_m, f)
        return (f[0], f[1], f[2], m[0], m[1], m[2])

    def compensate(self, raw: Sequence[float], r: np.ndarray) -> Wrench:
        """raw - bias - gravity: the external wrench on the tool, sensor frame."""
        g = self.gravity_wrench(r) if self.mass_kg else ZERO6
        b = self.bias
        return (raw[0] - b[0] - g[0], raw[1] - b[1] - g[1], raw[2] - b[2] - g[2],
                raw[3] - b[3] - g[3], raw[4] - b[4] - g[4], raw[5] - b[5] - g[5])


def _gravity_in_sensor(r: np.ndarray, g: float) -> tuple[float, float, float]:
    """R^T (0, 0, -g): gravity's acceleration on the sensor's axes (-g times R's third row,
    in plain floats: the products numpy's `-g * r[2]` computes)."""
    r20, r21, r22 = np.asarray(r)[2].tolist()
    ng = -g
    return (ng * r20, ng * r21, ng * r22)


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


class IdentificationError(ValueError):
    """The samples do not determine the tool (too few distinct orientations)."""


def identify(rotations: Sequence[np.ndarray], wrenches: Sequence[Sequence[float]],
             gravity_mps2: float = 9.81) -> ForceModel:
    """Least-squares bias, mass and centre of mass from free-space samples.

    Unknowns x = (b_f[3], b_m[3], m, m c[3]); per sample
        F = b_f + m gs,     M = b_m + (m c) x gs = b_m - [gs]_x (m c).
    """
    if len(rotations) != len(wrenches) or not rotations:
        raise IdentificationError("need one wrench per orientation")
    rows, rhs = [], []
    for r, w in zip(rotations, wrenches, strict=True):
        gs = _gravity_in_sensor(r, gravity_mps2)
        a = np.zeros((6, 10))
        a[0:3, 0:3] = np.eye(3)
        a[0:3, 6] = gs
        a[3:6, 3:6] = np.eye(3)
        a[3:6, 7:10] = -_skew(gs)
        rows.append(a)
        rhs.append(np.asarray(w, dtype=float))
    a = np.vstack(rows)
    y = np.concatenate(rhs)
    x, _, rank, _ = np.linalg.lstsq(a, y, rcond=None)
    if rank < 10:
        raise IdentificationError(f"orientations determine only {rank} of 10 unknowns "
                                  "(need at least three distinct pitches)")
    m = float(x[6])
    if m <= 1e-6:
        raise IdentificationError(f"identified tool mass {m:.4g} kg is not positive")
    com = x[7:10] / m
    res = (a @ x - y).reshape(-1, 6)[:, 0:3]
    return ForceModel(tuple(float(v) for v in x[0:6]), m, (float(com[0]), float(com[1]),
                      float(com[2])), gravity_mps2, float(np.sqrt(np.mean(res * res))))


def tare(model: ForceModel, r: np.ndarray, raw_mean: Sequence[float]) -> ForceModel:
    """The same tool model with the bias re-estimated at rest in free space at rotation r."""
    g = model.gravity_wrench(r) if model.mass_kg else ZERO6
    bias = tuple(float(raw_mean[i] - g[i]) for i in range(6))
    return ForceModel(bias, model.mass_kg, model.com_m, model.gravity_mps2, model.residual_n)


def to_base(r: np.ndarray, w: Sequence[float]) -> tuple[float, ...]:
    """A sensor-frame wrench's force and moment on the base axes (R f, R m)."""
    f = r @ np.asarray(w[0:3], dtype=float)
    m = r @ np.asarray(w[3:6], dtype=float)
    return (float(f[0]), float(f[1]), float(f[2]), float(m[0]), float(m[1]), float(m[2]))
