"""Fits of the tactile methods against independent computations."""

from __future__ import annotations

import numpy as np
import pytest

from firmware.geometry import circle_centre, plane, zero_crossing


def test_zero_crossing_of_a_noisy_line() -> None:
    rng = np.random.default_rng(3)
    s = np.linspace(0.1000, 0.1000 + 8e-6, 6)
    k, s_c = 5.0e5, 0.1000 - 1.3e-6
    f = k * (s - s_c) + rng.normal(0.0, 0.02, s.size)
    z, slope, res = zero_crossing(s, f)
    assert z == pytest.approx(s_c, abs=1e-7)
    assert slope == pytest.approx(k, rel=0.02)
    assert 0.0 < res < 0.05


def _circumcentre(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Textbook circumcentre of a triangle in 3-D (barycentric weights)."""
    la, lb, lc = (np.sum((b - c) ** 2), np.sum((c - a) ** 2), np.sum((a - b) ** 2))
    wa, wb, wc = la * (lb + lc - la), lb * (lc + la - lb), lc * (la + lb - lc)
    return (wa * a + wb * b + wc * c) / (wa + wb + wc)


def test_circle_centre_is_the_circumcentre_for_three_points_in_a_tilted_plane() -> None:
    rng = np.random.default_rng(8)
    for _ in range(20):
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        origin = rng.uniform(-1, 1, 3)
        pts = rng.uniform(-0.05, 0.05, (3, 3))
        pts -= np.outer((pts - origin) @ n, n)  # into the plane
        c, r = circle_centre(pts, origin, n)
        cc = _circumcentre(*pts)
        assert np.allclose(c, cc, atol=1e-9)
        assert r == pytest.approx(np.linalg.norm(pts[0] - cc), rel=1e-9)


def test_plane_through_points_and_projection_of_off_plane_edge_points() -> None:
    rng = np.random.default_rng(9)
    top = np.array([[0.45, -0.25, 0.12], [0.455, -0.25, 0.12], [0.45, -0.245, 0.12]])
    c, n = plane(top)
    assert np.allclose(n, [0, 0, 1]) and c[2] == pytest.approx(0.12)
    ang = rng.uniform(0, 2 * np.pi, 3)
    edge = np.column_stack([0.45 + 0.0115 * np.cos(ang), -0.25 + 0.0115 * np.sin(ang),
                            0.112 + rng.uniform(-0.002, 0.002, 3)])
    centre, r = circle_centre(edge, c, n)
    assert np.allclose(centre, [0.45, -0.25, 0.12], atol=1e-12)
    assert r == pytest.approx(0.0115)
