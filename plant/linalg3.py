"""3x3 linear algebra on plain floats (on three numbers numpy's call overhead exceeds the work)."""

from __future__ import annotations


def solve3(a00: float, a01: float, a02: float, a10: float, a11: float, a12: float,
           a20: float, a21: float, a22: float, b0: float, b1: float,
           b2: float) -> tuple[float, float, float]:
    """Solve the 3x3 linear system A x = b by Cramer's rule."""
    m0 = a11 * a22 - a12 * a21
    m1 = a10 * a22 - a12 * a20
    m2 = a10 * a21 - a11 * a20
    inv = 1.0 / (a00 * m0 - a01 * m1 + a02 * m2)
    x0 = (b0 * m0 - a01 * (b1 * a22 - a12 * b2) + a02 * (b1 * a21 - a11 * b2)) * inv
    x1 = (a00 * (b1 * a22 - a12 * b2) - b0 * m1 + a02 * (a10 * b2 - b1 * a20)) * inv
    x2 = (a00 * (a11 * b2 - b1 * a21) - a01 * (a10 * b2 - b1 * a20) + b0 * m2) * inv
    return x0, x1, x2


def newton_step(g1: float, c: tuple[float, ...], k: tuple[float, ...], gx: float, gy: float,
                 gz: float) -> tuple[float, float, float]:
    """The step s of ((1 + g) I + C K) s = -residual (C, K symmetric, upper triangles
    (00, 01, 02, 11, 12, 22); the product is not symmetric)."""
    c00, c01, c02, c11, c12, c22 = c
    k00, k01, k02, k11, k12, k22 = k
    return solve3(
        g1 + c00 * k00 + c01 * k01 + c02 * k02, c00 * k01 + c01 * k11 + c02 * k12,
        c00 * k02 + c01 * k12 + c02 * k22,
        c01 * k00 + c11 * k01 + c12 * k02, g1 + c01 * k01 + c11 * k11 + c12 * k12,
        c01 * k02 + c11 * k12 + c12 * k22,
        c02 * k00 + c12 * k01 + c22 * k02, c02 * k01 + c12 * k11 + c22 * k12,
        g1 + c02 * k02 + c12 * k12 + c22 * k22,
        -gx, -gy, -gz)
