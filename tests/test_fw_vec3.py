"""The PC's per-tick float arithmetic is bit-identical to the numpy code it replaced
(firmware.vec3, ForceModel.gravity_wrench, kinematics.rotation): the traces depend on it."""

from __future__ import annotations

import math
import random

import numpy as np

from firmware import kinematics as kin
from firmware.forcemodel import ForceModel
from firmware.vec3 import cross

# Signed zeros, +-pi, tiny and ordinary values: where a rewrite could change a sign or a bit.
SPECIAL = (0.0, -0.0, math.pi, -math.pi, math.pi / 2, -math.pi / 2, 1e-300, -1e-300, 5e-324,
           3.0, -3.0)


def _cases(n: int, lo: float, hi: float) -> list[tuple[float, float]]:
    rnd = random.Random(8)
    return ([(a, b) for a in SPECIAL for b in SPECIAL]
            + [(rnd.uniform(lo, hi), rnd.uniform(lo, hi)) for _ in range(n)])


def _numpy_rotation(yaw: float, pitch: float) -> np.ndarray:
    """kinematics.rotation as it was: the product of the two matrices."""
    cy, sy = math.cos(yaw), math.sin(yaw)
    cp, sp = math.cos(pitch), math.sin(pitch)
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    ry_rx = np.array([[cp, 0.0, -sp], [0.0, -1.0, 0.0], [-sp, 0.0, -cp]])
    return rz @ ry_rx


def _numpy_gravity_wrench(model: ForceModel, r: np.ndarray) -> tuple[float, ...]:
    """ForceModel.gravity_wrench as it was, with numpy."""
    f = model.mass_kg * (-model.gravity_mps2 * np.asarray(r)[2, :])
    m = np.cross(np.asarray(model.com_m), f)
    return tuple(float(v) for v in (*f, *m))


def test_rotation_is_the_matrix_product_bit_for_bit() -> None:
    for yaw, pitch in _cases(20000, -4.0, 4.0):
        assert kin.rotation(yaw, pitch).tobytes() == _numpy_rotation(yaw, pitch).tobytes()


def test_cross_is_numpys_bit_for_bit() -> None:
    rnd = random.Random(9)
    for _ in range(20000):
        a = [rnd.choice(SPECIAL) if rnd.random() < 0.2 else rnd.uniform(-50, 50)
             for _ in range(3)]
        b = [rnd.choice(SPECIAL) if rnd.random() < 0.2 else rnd.uniform(-50, 50)
             for _ in range(3)]
        assert np.array(cross(a, b)).tobytes() == np.cross(np.array(a), np.array(b)).tobytes()


def test_gravity_wrench_is_the_numpy_formula_bit_for_bit() -> None:
    model = ForceModel((0.1, -0.2, 0.3, 0.01, -0.02, 0.03), 0.83, (0.0012, -0.0007, 0.061))
    for yaw, pitch in _cases(5000, -4.0, 4.0):
        r = kin.rotation(yaw, pitch)
        got = model.gravity_wrench(r)
        assert np.array(got).tobytes() == np.array(_numpy_gravity_wrench(model, r)).tobytes()
        assert all(type(v) is float for v in got)
