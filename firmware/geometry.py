"""Fits the tactile methods need (paper 3.1, 3.2): a line's zero crossing, a plane, a circle.

Plain numpy; each function takes and returns base-frame numbers in metres (and newtons).
"""

from __future__ import annotations

import numpy as np


def zero_crossing(s: np.ndarray, f: np.ndarray) -> tuple[float, float, float]:
    """Least-squares line f = a + b s; (s where it crosses zero, slope b, RMS residual)."""
    s = np.asarray(s, dtype=float)
    f = np.asarray(f, dtype=float)
    if s.size < 2 or np.ptp(s) <= 0.0:
        raise ValueError("need readings at two or more distinct positions")
    b, a = np.polyfit(s, f, 1)
    if b == 0.0:
        raise ValueError("force does not change with position")
    res = f - (a + b * s)
    return float(-a / b), float(b), float(np.sqrt(np.mean(res * res)))


def plane(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Best plane through >= 3 points: (centroid, unit normal with non-negative z)."""
    p = np.asarray(points, dtype=float)
    if p.shape[0] < 3:
        raise ValueError("a plane needs three points")
    c = p.mean(axis=0)
    _, sv, vt = np.linalg.svd(p - c)
    if sv[1] < 1e-9:
        raise ValueError("the points are collinear")
    n = vt[2]
    return c, (n if n[2] >= 0.0 else -n)


def circle_centre(points: np.ndarray, origin: np.ndarray, normal: np.ndarray
                  ) -> tuple[np.ndarray, float]:
    """Project >= 3 points onto the plane (origin, normal); the centre of the least-squares
    circle through them (exactly the circumcentre for three) and its radius."""
    p = np.asarray(points, dtype=float)
    n = np.asarray(normal, dtype=float) / np.linalg.norm(normal)
    proj = p - np.outer((p - origin) @ n, n)
    # In-plane axes e1, e2; circle |x - c|^2 = r^2 is linear in (c, r^2 - |c|^2).
    e1 = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    uv = np.column_stack([(proj - origin) @ e1, (proj - origin) @ e2])
    a = np.column_stack([2.0 * uv, np.ones(len(uv))])
    y = (uv * uv).sum(axis=1)
    sol, _, rank, _ = np.linalg.lstsq(a, y, rcond=None)
    if rank < 3:
        raise ValueError("the edge points are collinear")
    cu, cv, k = sol
    r = float(np.sqrt(k + cu * cu + cv * cv))
    return origin + cu * e1 + cv * e2, r
