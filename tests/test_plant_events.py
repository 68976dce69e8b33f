"""Plant events behind the plant faults: a tool break, a local hard spot, the femur slipping in
its fixator; checked against the plant's ground truth and computations written here."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from emulator.config import SystemConfig
from emulator.system import build_system
from harness.faults.inject import Injector
from harness.faults.plant import SLIP_STEP_S
from harness.faults.spec import parse_spec
from plant import Plant, PlantConfig
from plant import kinematics as K
from plant.bone import Bone
from plant.config import FEMUR_DEFAULT_POSE, SPINDLE, FemurBlockSpec, Z
from plant.workspace import retractor

G = PlantConfig().gravity_mps2
CT_ORIGIN = np.array(FEMUR_DEFAULT_POSE[0:3])


def _run(p: Plant, t_s: float) -> None:
    base = p.t_ns
    for k in range(1, round(t_s * 4000) + 1):
        p.advance_to(base + k * 250_000)


def _cutter_at(tip: tuple[float, float, float], offset=None) -> Plant:
    cfg = PlantConfig(initial_tool="cutter")
    p = Plant(cfg, np.random.default_rng(0))
    q = K.inverse((*tip, 0.3, 0.0), cfg.geometry.l1_m, cfg.geometry.l2_m,
                  offset or cfg.tool("cutter").offset_m, 1)
    p.reset_state(q)
    return p


def _plunge(p: Plant, push_n: float = 30.0, t_s: float = 1.0) -> None:
    """Spindle at speed, Z pushing the tool down with `push_n`."""
    p.set_power(True)
    for a in range(6):
        p.set_amp_enable(a, True)
    p.set_amp_input(SPINDLE, 8.0)
    zj = p.cfg.joints[Z]
    p.set_amp_input(Z, (p.cfg.gravity_load - push_n) / zj.output_torque_per_volt)
    _run(p, t_s)


# -- tool break -------------------------------------------------------------------------------
def test_a_broken_tool_is_shorter_and_lighter_by_what_broke_off():
    p = Plant(PlantConfig(initial_tool="cutter"), np.random.default_rng(0))
    before, w_before = p.truth(), p.sensor_wrench()
    p.break_tool(0.006, 0.0015, 0.005)
    after, w_after = p.truth(), p.sensor_wrench()
    # the tool points straight down (pitch 0): its end is 6 mm higher, nothing else moved
    assert after.tip_m == pytest.approx(np.add(before.tip_m, (0.0, 0.0, 0.006)), abs=1e-12)
    assert after.q == before.q and after.tool == "cutter"
    # the sensor carries 5 g less: its z force changes by m g, along the sensor's z axis
    d = np.subtract(w_after, w_before)
    assert math.hypot(*d[0:3]) == pytest.approx(0.005 * G, rel=1e-9)
    # a new tool mounted: whole again
    p.select_tool("cutter")
    assert p.truth().tip_m == pytest.approx(before.tip_m, abs=1e-12)


def test_a_broken_burr_no_longer_cuts_it_presses_on_the_bone():
    top = FemurBlockSpec().bone_max_m[2]
    whole = _cutter_at((0.56, 0.0, top + 0.003 + 0.0002))
    _plunge(whole)
    assert whole.truth().removed_volume_m3 > 1e-8
    # The same arm pose with the burr broken off 6 mm: the stub (r 1.5 mm) ends 6 mm higher,
    # so put the arm 6 mm lower to start it at the same height above the bone.
    broken = _cutter_at((0.56, 0.0, top + 0.003 + 0.0002 - 0.006))
    broken.break_tool(0.006, 0.0015, 0.005)
    _plunge(broken)
    tr = broken.truth()
    assert tr.removed_volume_m3 == 0.0
    assert tr.contact_force_n[2] > 20.0          # held by the bone's surface
    assert tr.tip_m[2] > top + 0.0015 - 0.0005    # the stub rests on the surface


def test_tool_break_fault_through_the_injector():
    system = build_system(SystemConfig(), 0)
    inj = Injector(system, (parse_spec("plant.tool_break:length_lost_m=0.01@t=0.05,for=0.05"),))
    tip0 = system.truth().tip_m
    system.run(70_000_000)
    assert system.truth().tip_m[2] == pytest.approx(tip0[2] + 0.01, abs=2e-4)
    system.run(120_000_000)
    assert system.truth().tip_m[2] == pytest.approx(tip0[2], abs=2e-4)   # a new tool
    assert inj.records[0].cleared_ns == 100_000_000


# -- local hard spot --------------------------------------------------------------------------
def test_hard_spot_scales_only_the_ball_and_goes_away_again():
    p = Plant(PlantConfig(initial_tool="cutter"), np.random.default_rng(0))
    fresh = Bone(FemurBlockSpec())
    bone = p.workspace.bone
    centre_ct, r = np.array([0.01, -0.01, -0.02]), 0.004
    centre = CT_ORIGIN + centre_ct
    rng = np.random.default_rng(7)
    pts = centre + rng.uniform(-1.5 * r, 1.5 * r, size=(600, 3))
    remove = p.add_bone_hard_spot(tuple(centre_ct), r, 3.0)
    inside = 0
    for x, y, z in pts:
        # voxel centres decide; points 1 voxel away from the sphere surface are unambiguous
        d = np.linalg.norm(np.array([x, y, z]) - centre)
        if abs(d - r) < fresh.voxel:
            continue
        want = fresh.hardness_at(x, y, z) * (3.0 if d < r else 1.0)
        inside += d < r
        assert bone.hardness_at(x, y, z) == pytest.approx(want), (x, y, z)
    assert inside > 40
    bone.remove_sphere(*centre, 0.001)   # cut a bit of it, then take the spot away
    remove()
    assert bone.hardness_at(*centre) == 0.0                      # cut stays cut
    edge = centre + (0.003, 0.0, 0.0)
    assert bone.hardness_at(*edge) == fresh.hardness_at(*edge)   # the rest as before


def test_a_burr_plunging_into_a_hard_spot_goes_slower_than_beside_it():
    top = FemurBlockSpec().bone_max_m[2]
    depths = {}
    for name, x in (("spot", 0.56), ("beside", 0.575)):
        p = _cutter_at((x, 0.0, top + 0.003 + 0.0002))
        p.add_bone_hard_spot((0.0, 0.0, -0.003), 0.006, 5.0)
        _plunge(p)
        depths[name] = top - p.truth().tip_m[2]
    assert depths["beside"] > depths["spot"] + 0.0005


# -- femur slipping in its fixator ------------------------------------------------------------
def _moved(p_base: np.ndarray, t: np.ndarray, rot: tuple[float, float, float]) -> np.ndarray:
    r = Rotation.from_euler("xyz", rot).as_matrix()   # extrinsic x, y, z: Rz Ry Rx
    return (p_base - CT_ORIGIN) @ r.T + CT_ORIGIN + t


@pytest.mark.parametrize("t,rot", [((0.002, 0.0, 0.0), (0.0, 0.0, 0.0)),
                                   ((0.0, -0.001, 0.0005), (0.02, -0.01, 0.05))])
def test_a_slipped_femur_moves_its_pins_and_bone_but_not_the_holder(t, rot):
    p = Plant(PlantConfig(initial_tool="cutter"), np.random.default_rng(0))
    sockets0 = np.array(p.truth().pin_sockets_m)
    holder = p.workspace.primitives["holder"]
    p.set_femur_displacement(t, rot)
    want = _moved(sockets0, np.array(t), rot)
    assert np.array(p.truth().pin_sockets_m) == pytest.approx(want, abs=1e-12)
    assert p.workspace.primitives["holder"] is holder
    # the bone's material moved with it: hardness at a moved point is the old one's
    fresh = Bone(FemurBlockSpec())
    for q in np.random.default_rng(1).uniform((0.53, -0.04, 0.05), (0.59, 0.04, 0.099),
                                              size=(50, 3)):
        assert p.workspace.bone.hardness_at(*_moved(q, np.array(t), rot)) == \
            fresh.hardness_at(*q)
    # back to zero: the block as placed
    p.set_femur_displacement((0.0, 0.0, 0.0))
    assert np.array(p.truth().pin_sockets_m) == pytest.approx(sockets0, abs=0)


def test_a_cut_into_a_slipped_femur_lands_displaced_in_the_bone():
    """The cut happens where the burr is in the base frame; in the bone that is the burr's
    position minus the slip: the swept record (bone frame) says so."""
    top = FemurBlockSpec().bone_max_m[2]
    p = _cutter_at((0.56, 0.0, top + 0.003 + 0.0002))
    p.set_femur_displacement((0.003, 0.0, 0.0))
    _plunge(p, t_s=0.5)
    swept = np.array(p.bone_swept())
    assert len(swept) > 5
    assert swept[:, 0] == pytest.approx(0.56 - 0.003, abs=3e-4)   # burr x in the bone frame
    assert swept[:, 1] == pytest.approx(0.0, abs=3e-4)


def test_femur_slip_fault_slides_at_its_rate_from_the_trigger():
    system = build_system(SystemConfig(), 0)
    Injector(system, (parse_spec("plant.femur_slip:dx_m=0.004,slip_s=0.02@t=0.05"),))
    system.run(60_000_000)                   # half-way through the slide
    _r, o = system.plant_clock.sync().femur_displacement()
    assert o[0] == pytest.approx(0.002, abs=0.004 * SLIP_STEP_S / 0.02 + 1e-12)
    system.run(80_000_000)
    assert system.plant_clock.sync().femur_displacement()[1] == pytest.approx(
        (0.004, 0.0, 0.0), abs=1e-15)


def test_femur_slip_under_a_holding_force_waits_for_the_contact_force():
    system = build_system(SystemConfig(), 0)
    Injector(system, (parse_spec("plant.femur_slip:dx_m=0,dz_m=-0.001,holding_force_n=5@t=0.01"),))
    system.run(50_000_000)
    plant = system.plant_clock.sync()
    assert plant.femur_displacement()[1] == (0.0, 0.0, 0.0)      # no force yet: it holds
    # something presses on the tool: a soft block 1 mm into the tool's sphere (about 20 N)
    tip = plant.truth().tip_m
    r = plant.cfg.tool(plant.tool).radius_m
    plant.add_primitive(retractor("press", (tip[0], tip[1], tip[2] - r - 0.02 + 0.001),
                                  (0.02, 0.02, 0.02)))
    t_press = system.env.now
    system.run(t_press + 5_000_000)
    assert plant.truth().contact_force_n[2] > 5.0
    assert system.plant_clock.sync().femur_displacement()[1] == pytest.approx(
        (0.0, 0.0, -0.001), abs=1e-15)
    hist = [e for e in system.events.events if e.kind == "fault_injected"]
    assert hist and hist[0].t_ns == 10_000_000
