"""CT-to-robot registration from paired points (the three locator pins).

Rigid fit (least squares, Arun / Umeyama by SVD): with centroids p_bar (CT), q_bar (base)
and H = sum (p_i - p_bar)(q_i - q_bar)^T = U S V^T,

    R = V diag(1, 1, det(V U^T)) U^T,     t = q_bar - R p_bar,     q ~= R p + t.

The diag(1, 1, -1) case is the reflection: when the best orthogonal fit is a reflection
(noisy or nearly collinear points), the smallest singular direction is flipped so R stays a
rotation.

Errors (Fitzpatrick, West & Maurer 1998, "Predicting error in rigid-body point-based
registration"): FRE = RMS residual of the fiducials; the fiducial localisation error estimated
from it, FLE^2 = FRE^2 N / (N - 2); and the expected target registration error at r,

    TRE^2(r) = FLE^2 / N * (1 + 1/3 * sum_k d_k^2 / f_k^2),

d_k the distance of r from the k-th principal axis of the fiducial configuration, f_k the RMS
distance of the fiducials from that axis.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Registration:
    """q_base = rotation @ p_ct + translation_m; errors in metres."""

    rotation: tuple[tuple[float, float, float], ...]
    translation_m: tuple[float, float, float]
    fre_m: float
    fle_m: float

    def matrix(self) -> list[list[float]]:
        """4x4 homogeneous CT-to-base transform as a list of 4 rows."""
        r = self.rotation
        t = self.translation_m
        return [[*r[0], t[0]], [*r[1], t[1]], [*r[2], t[2]], [0.0, 0.0, 0.0, 1.0]]

    def apply(self, p_ct: Sequence[float]) -> np.ndarray:
        return np.asarray(self.rotation) @ np.asarray(p_ct, dtype=float) + np.asarray(
            self.translation_m)


def rigid_fit(ct: Sequence[Sequence[float]], base: Sequence[Sequence[float]]
              ) -> tuple[np.ndarray, np.ndarray]:
    """(R, t) minimising sum |R p_i + t - q_i|^2, R a proper rotation."""
    p = np.asarray(ct, dtype=float)
    q = np.asarray(base, dtype=float)
    if p.shape != q.shape or p.ndim != 2 or p.shape[1] != 3 or p.shape[0] < 3:
        raise ValueError("need three or more paired 3-D points")
    pc, qc = p.mean(axis=0), q.mean(axis=0)
    h = (p - pc).T @ (q - qc)
    u, s, vt = np.linalg.svd(h)
    if s[1] < 1e-12 * max(s[0], 1e-300):
        raise ValueError("the points are collinear: the rotation about their line is free")
    d = np.sign(np.linalg.det(vt.T @ u.T))
    r = vt.T @ np.diag([1.0, 1.0, d if d != 0 else 1.0]) @ u.T
    return r, qc - r @ pc


def register_points(ct: Sequence[Sequence[float]], base: Sequence[Sequence[float]]
                    ) -> Registration:
    """The rigid fit with its FRE and FLE estimate."""
    r, t = rigid_fit(ct, base)
    p = np.asarray(ct, dtype=float)
    q = np.asarray(base, dtype=float)
    res = (p @ r.T + t) - q
    fre = float(np.sqrt(np.mean(np.sum(res * res, axis=1))))
    n = len(p)
    fle = fre * np.sqrt(n / (n - 2)) if n > 2 else float("nan")
    return Registration(tuple(tuple(float(v) for v in row) for row in r),
                        tuple(float(v) for v in t), fre, float(fle))


def predicted_tre(ct: Sequence[Sequence[float]], target_ct: Sequence[float],
                  fle_m: float) -> float:
    """Fitzpatrick's expected TRE (RMS, m) at a CT-frame target for an isotropic FLE."""
    p = np.asarray(ct, dtype=float)
    n = len(p)
    c = p.mean(axis=0)
    x = p - c
    _, _, vt = np.linalg.svd(x)
    r = np.asarray(target_ct, dtype=float) - c
    total = 0.0
    for k in range(3):
        axis = vt[k]
        # squared distances from the k-th principal axis (through the centroid)
        d2 = float(r @ r - (r @ axis) ** 2)
        f2 = float(np.mean(np.sum(x * x, axis=1) - (x @ axis) ** 2))
        total += d2 / f2
    return float(np.sqrt(fle_m * fle_m / n * (1.0 + total / 3.0)))
