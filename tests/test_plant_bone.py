"""Bone cutting, swept volume and overcut; the surgeon's hand; obstacles appearing."""

from __future__ import annotations

import math

import numpy as np

from plant import Plant, PlantConfig
from plant import kinematics as K
from plant.bone import Bone, box_cavity_sdf, overcut_m
from plant.config import SPINDLE, FemurBlockSpec, Z
from plant.workspace import retractor


def _run(p: Plant, t_s: float) -> None:
    base = p.t_ns
    for k in range(1, round(t_s * 4000) + 1):
        p.advance_to(base + k * 250_000)


def _place(p: Plant, tip: tuple[float, float, float]) -> None:
    q = K.inverse((*tip, 0.3, 0.0), p.cfg.geometry.l1_m, p.cfg.geometry.l2_m,
                  p.cfg.tool(p.tool).offset_m, 1)
    p.reset_state(q)


def test_hardness_field_has_a_cortical_shell() -> None:
    b = Bone(FemurBlockSpec())
    assert b.hardness_at(0.56, 0.0, 0.0995) == 1.0         # 0.5 mm under the top: cortical
    assert b.hardness_at(0.56, 0.0, 0.07) == 0.25          # core: cancellous
    assert b.hardness_at(0.56, 0.0, 0.11) == 0.0           # outside


def test_remove_sphere_volume_matches_sphere() -> None:
    b = Bone(FemurBlockSpec())
    r = 0.003
    v = b.remove_sphere(0.56, 0.0, 0.07, r)
    assert math.isclose(v, 4 / 3 * math.pi * r ** 3, rel_tol=0.05)
    assert b.remove_sphere(0.56, 0.0, 0.07, r) == 0.0       # already gone


def test_overcut_against_a_box_cavity_closed_form() -> None:
    sdf = box_cavity_sdf((0.0, 0.0, 0.0), (0.01, 0.01, 0.01))
    swept = [(0.005, 0.005, 0.005, 0.003), (0.009, 0.005, 0.005, 0.003)]
    # the second sphere reaches x = 0.012, 2 mm past the wall at x = 0.01
    assert math.isclose(overcut_m(swept, sdf), 0.002, abs_tol=1e-12)
    assert overcut_m(swept[:1], sdf) == 0.0


def _plunge(spindle_volts: float, hardness_scale: float = 1.0) -> tuple[float, float, float]:
    """Cutter pushed down into the bone top by Z (weight minus amp = 30 N)."""
    cfg = PlantConfig(initial_tool="cutter")
    p = Plant(cfg, np.random.default_rng(0))
    p.set_bone_hardness_scale(hardness_scale)
    _place(p, (0.56, 0.0, 0.10 + 0.003 + 0.0002))
    p.set_power(True)
    for a in range(6):
        p.set_amp_enable(a, True)
    p.set_amp_input(SPINDLE, spindle_volts)
    zj = cfg.joints[Z]
    p.set_amp_input(Z, (cfg.gravity_load - 30.0) / zj.output_torque_per_volt)
    _run(p, 1.0)
    tr = p.truth()
    return tr.tip_m[2], tr.removed_volume_m3, tr.contact_force_n[2]


def test_spinning_cutter_removes_bone_and_a_stalled_one_does_not() -> None:
    z_cut, vol_cut, f_cut = _plunge(8.0)
    z_stall, vol_stall, f_stall = _plunge(0.0)
    assert vol_stall == 0.0
    assert vol_cut > 1e-8
    assert z_cut < z_stall - 0.002          # it went into the bone
    assert f_stall > 15.0                   # the stalled burr is held by the bone


def test_harder_bone_cuts_slower() -> None:
    z_soft, _, _ = _plunge(8.0, 1.0)
    z_hard, _, _ = _plunge(8.0, 3.0)
    assert z_hard > z_soft + 0.0005


def test_hand_pulls_the_tool_to_its_target() -> None:
    cfg = PlantConfig(with_environment=False)
    p = Plant(cfg, np.random.default_rng(0))
    start = p.truth().tip_m
    target = (start[0] - 0.02, start[1] + 0.01, start[2])
    p.set_power(True)
    for a in range(5):
        p.set_amp_enable(a, True)
    p.set_amp_input(Z, cfg.gravity_load / cfg.joints[Z].output_torque_per_volt)
    p.set_hand(True, target)
    # the sensor reads the hand's pull from the first instant
    _run(p, 0.001)
    hand = np.array(p.truth().hand_force_n)
    assert np.linalg.norm(hand) > 0.9 * 300.0 * math.hypot(0.02, 0.01) * 0.9
    _run(p, 3.0)
    tip = np.array(p.truth().tip_m)
    # It stops where the hand spring balances the joints' Coulomb friction (theta-1: 1.5 N m
    # at ~0.55 m is ~2.7 N, i.e. ~9 mm of a 300 N/m spring), having covered most of 22 mm.
    assert np.linalg.norm(tip[:2] - np.array(target[:2])) < 0.010
    p.set_hand(False)
    _run(p, 0.01)
    assert p.truth().hand_force_n == (0.0, 0.0, 0.0)


def test_obstacle_appears_and_goes() -> None:
    cfg = PlantConfig()
    p = Plant(cfg, np.random.default_rng(0))
    _place(p, (0.56, 0.0, 0.13))
    p.set_tool_force((0.0, 0.0, 0.0))
    p.add_primitive(retractor(centre_m=(0.56, 0.0, 0.13)))
    _run(p, 0.01)
    assert any(c.key == "retractor" for c in p.truth().contacts)
    p.remove_primitive("retractor")
    _run(p, 0.01)
    assert not p.truth().contacts


def test_harder_bone_slows_a_stalled_burr_at_once() -> None:
    """Hardness scaled while a stalled burr creeps into the bone takes effect at once: at the
    same push, a dashpot ten times stiffer creeps ten times slower (v = F / c)."""
    cfg = PlantConfig(initial_tool="cutter")
    p = Plant(cfg, np.random.default_rng(0))
    _place(p, (0.56, 0.0, 0.10 + 0.003 + 0.0002))
    p.set_power(True)
    for a in range(6):
        p.set_amp_enable(a, True)
    zj = cfg.joints[Z]
    p.set_amp_input(Z, (cfg.gravity_load - 30.0) / zj.output_torque_per_volt)

    def creep(t_s: float) -> tuple[float, float]:
        """Mean tip speed into the bone (m/s) over t_s, and the mean push (N) over it."""
        z0 = p.truth().tip_m[2]
        base = p.t_ns
        f = []
        for k in range(1, round(t_s * 4000) + 1):
            p.advance_to(base + k * 250_000)
            f.append(p.truth().contact_force_n[2])
        return (z0 - p.truth().tip_m[2]) / t_s, float(np.mean(f))

    _run(p, 0.3)                       # settled on the bone, creeping
    v_soft, f_soft = creep(0.1)
    p.set_bone_hardness_scale(10.0)
    _run(p, 0.01)                      # the arm's transient (ms)
    v_hard, f_hard = creep(0.1)
    assert v_soft > 0.0 and f_soft > 15.0
    assert math.isclose(f_hard, f_soft, rel_tol=0.05)     # the same push ...
    assert math.isclose(v_soft / v_hard, 10.0, rel_tol=0.2)   # ... ten times the resistance


def test_posed_and_slipped_bone_moves_rigidly() -> None:
    """A femur placed in a tilted pose and then slipped: every material point keeps its
    hardness at its moved place (the slip applied here with numpy), the swept
    record stays where the block was placed, and the box holds the moved corners."""
    pose = (0.52, 0.05, 0.11, 0.10, -0.15, 0.40)
    spec = FemurBlockSpec(pose=pose)
    placed, slipped = Bone(spec), Bone(spec)
    r_slip = np.array([[math.cos(0.05), -math.sin(0.05), 0], [math.sin(0.05), math.cos(0.05), 0],
                       [0, 0, 1]])
    o_slip = np.array([0.002, -0.001, 0.0005])
    slipped.set_displacement(tuple(map(tuple, r_slip)), tuple(o_slip))
    rng = np.random.default_rng(7)
    lo, hi = np.array(placed.bbox[:3]), np.array(placed.bbox[3:])
    inside = 0
    for p in rng.uniform(lo, hi, size=(400, 3)):
        h = placed.hardness_at(*p)
        inside += h > 0
        q = r_slip @ p + o_slip
        assert math.isclose(slipped.hardness_at(*q), h, abs_tol=1e-6)
        assert all(slipped.bbox[i] - 1e-12 <= q[i] <= slipped.bbox[3 + i] for i in range(3)
                   if h > 0)
    assert inside > 50  # the sample reached the bone, not only the box around it
    c = r_slip @ np.array([0.56, 0.0, 0.09]) + o_slip
    slipped.remove_sphere(*c, 0.002)
    assert np.allclose(slipped.swept[-1][:3], [0.56, 0.0, 0.09], atol=1e-12)


def _numpy_hardness(b: Bone, x: float, y: float, z: float) -> float:
    """`Bone.hardness_at` as it was written with numpy indexing (default pose, in place)."""
    lo = b.lo
    i, j, k = (int((p - lo[a]) / b.voxel) for a, p in enumerate((x, y, z)))
    if x < lo[0] or y < lo[1] or z < lo[2]:
        return 0.0
    if i >= b.shape[0] or j >= b.shape[1] or k >= b.shape[2]:
        return 0.0
    return float(b.hardness[i, j, k]) * b.hardness_scale


def _numpy_ball(b: Bone, x: float, y: float, z: float,
                r: float) -> tuple[tuple[slice, slice, slice], np.ndarray | None]:
    """`Bone._ball` as it was written, in numpy throughout (default pose)."""
    lo, n = b.lo, b.shape
    i0, j0, k0 = (max(int((p - r - lo[a]) / b.voxel), 0) for a, p in enumerate((x, y, z)))
    i1, j1, k1 = (min(int((p + r - lo[a]) / b.voxel) + 1, n[a]) for a, p in enumerate((x, y, z)))
    sl = (slice(i0, i1), slice(j0, j1), slice(k0, k1))
    if i0 >= i1 or j0 >= j1 or k0 >= k1:
        return sl, None
    ci = lo[0] + (np.arange(i0, i1) + 0.5) * b.voxel - x
    cj = lo[1] + (np.arange(j0, j1) + 0.5) * b.voxel - y
    ck = lo[2] + (np.arange(k0, k1) + 0.5) * b.voxel - z
    return sl, (ci[:, None, None] ** 2 + cj[None, :, None] ** 2 + ck[None, None, :] ** 2) <= r * r


def _numpy_grid(spec: FemurBlockSpec) -> np.ndarray:
    """The hardness grid as it was built, from the full distance-to-surface field."""
    lo, hi = np.array(spec.bone_min_m, dtype=float), np.array(spec.bone_max_m, dtype=float)
    shape = tuple(int(s) for s in np.maximum(np.round((hi - lo) / spec.voxel_m).astype(int), 1))
    cx, cy, cz = np.meshgrid(*[np.arange(n) for n in shape], indexing="ij", sparse=True)
    centres = [lo[a] + (g + 0.5) * spec.voxel_m for a, g in enumerate((cx, cy, cz))]
    d = [np.minimum(centres[a] - lo[a], hi[a] - centres[a]) for a in range(3)]
    depth = np.minimum(np.minimum(d[0], d[1]), d[2])
    grid = np.where(depth < spec.cortical_thickness_m, spec.cortical_hardness,
                    spec.cancellous_hardness).astype(np.float32)
    return np.broadcast_to(grid, shape).copy()


def test_the_hardness_grid_is_the_distance_field_one() -> None:
    for spec in (FemurBlockSpec(), FemurBlockSpec(voxel_m=0.0007, cortical_thickness_m=0.0041,
                                                  cancellous_hardness=0.3)):
        grid = Bone(spec).hardness
        assert grid.dtype == np.float32 and grid.flags.c_contiguous
        np.testing.assert_array_equal(grid, _numpy_grid(spec))


def test_flat_lookup_and_ball_clearing_match_the_numpy_versions_bit_for_bit() -> None:
    """`hardness_at` (through the flat view) and `remove_sphere` (voxel by voxel) against the
    numpy indexing and the numpy ball mask: the same values and the same voxels cleared, for
    overlapping cuts along a path, balls cut off by the block's faces and corners, and a hard
    spot made after the first cuts (its change shows through the flat view)."""
    rng = np.random.default_rng(3)
    spec = FemurBlockSpec()
    fast, ref = Bone(spec), Bone(spec)
    lo, hi = np.asarray(spec.bone_min_m), np.asarray(spec.bone_max_m)
    path = np.cumsum(rng.normal(0.0, 2.0e-4, size=(300, 3)), axis=0) + (0.56, 0.0, 0.095)
    corners = rng.uniform(lo - 0.004, lo + 0.002, size=(20, 3))
    faces = rng.uniform(lo, hi, size=(20, 3))
    faces[:, 2] = hi[2] + rng.uniform(-0.003, 0.003, 20)
    for n, c in enumerate(np.concatenate([path, corners, faces])):
        if n == 100:
            for b in (fast, ref):
                b.scale_region((0.56, 0.0, 0.09), 0.004, 3.0)
        x, y, z = (float(v) for v in c)
        r = float(rng.choice([0.003, 0.0012, 0.0002]))
        sl, mask = _numpy_ball(ref, x, y, z, r)
        want = 0.0
        if mask is not None:
            block = ref.hardness[sl]
            want = int(np.count_nonzero(block[mask])) * ref.voxel ** 3
            block[mask] = 0.0
        assert fast.remove_sphere(x, y, z, r) == want
    np.testing.assert_array_equal(fast.hardness, ref.hardness)
    fast.hardness_scale = 1.7
    ref.hardness_scale = 1.7
    for p in rng.uniform(lo - 0.002, hi + 0.002, size=(3000, 3)):
        x, y, z = (float(v) for v in p)
        assert fast.hardness_at(x, y, z) == _numpy_hardness(ref, x, y, z)
