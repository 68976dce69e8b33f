"""The voxel bone in a moved femur: the same cut as in the default pose, moved rigidly."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from plant.bone import Bone
from plant.config import FEMUR_DEFAULT_POSE, FemurBlockSpec


def _rot(rx: float, ry: float, rz: float) -> np.ndarray:
    """Rz Ry Rx written out independently of plant.posed."""
    cx, sx, cy, sy, cz, sz = (math.cos(rx), math.sin(rx), math.cos(ry), math.sin(ry),
                              math.cos(rz), math.sin(rz))
    rxm = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    rym = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rzm = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return rzm @ rym @ rxm


def test_moved_bone_cuts_what_the_default_bone_cuts_moved() -> None:
    """Spheres removed at posed points clear the same voxels, and the hardness probed at posed
    points equals the default bone's at the original points (cortical shell included)."""
    rng = np.random.default_rng(7)
    spec = FemurBlockSpec()
    pose = (0.55, 0.02, 0.11, 0.08, -0.06, 0.4)
    moved = Bone(replace(spec, pose=pose))
    still = Bone(spec)
    r, t, d = _rot(*pose[3:]), np.asarray(pose[:3]), np.asarray(FEMUR_DEFAULT_POSE[:3])

    def posed(p: np.ndarray) -> tuple[float, float, float]:
        q = r @ (p - d) + t
        return float(q[0]), float(q[1]), float(q[2])

    lo, hi = np.asarray(spec.bone_min_m), np.asarray(spec.bone_max_m)
    for _ in range(6):
        c = rng.uniform(lo + 0.004, hi - 0.004)
        c[2] = hi[2] - rng.uniform(0.0, 0.004)      # near the top: cortical and cancellous
        assert moved.remove_sphere(*posed(c), 0.003) == still.remove_sphere(*c, 0.003)
    np.testing.assert_array_equal(moved.hardness, still.hardness)
    for p in rng.uniform(lo - 0.002, hi + 0.002, size=(300, 3)):
        assert moved.hardness_at(*posed(p)) == still.hardness_at(*p)
    # The record is in the base frame, and the box around the posed block holds every corner.
    assert np.allclose(moved.swept[0][:3], posed(np.asarray(still.swept[0][:3])))
    bb = np.asarray(moved.bbox)
    for b in range(8):
        corner = np.array([(lo, hi)[b >> a & 1][a] for a in range(3)])
        q = np.asarray(posed(corner))
        assert np.all(q >= bb[:3] - 1e-12) and np.all(q <= bb[3:] + 1e-12)
