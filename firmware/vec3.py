"""3-vector helpers on plain floats for the PC's per-tick path (on three numbers numpy's call
overhead is most of the cost: `numpy.cross` alone took about 70 us a call).

Each function performs exactly the floating-point operations numpy does for the same result,
in the same order, so the numbers are bit-identical to the numpy code they replace
(tests/test_fw_vec3.py checks that against numpy)."""

from __future__ import annotations

from collections.abc import Sequence

Vec3 = tuple[float, float, float]


def cross(a: Sequence[float], b: Sequence[float]) -> Vec3:
    """a x b, as `numpy.cross` computes it for two 3-vectors (one product per term, then the
    difference: a1 b2 - a2 b1, a2 b0 - a0 b2, a0 b1 - a1 b0)."""
    a0, a1, a2 = a[0], a[1], a[2]
    b0, b1, b2 = b[0], b[1], b[2]
    return (a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0)
