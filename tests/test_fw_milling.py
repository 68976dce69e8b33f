"""Cut path from a CT-frame cavity, and the `mill` verb on a fake PC context."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from fakehal import FakeBoardHal

from firmware import kinematics as kin
from firmware.cutpath import Cavity, CtPose, cut_path
from firmware.milling import MillCavity, MillSettings, MillVerb, path_of, segment_gains
from firmware.pc import PcConfig
from firmware.timewarp import WarpLimits, derive_gains

R = 0.003
CAV = Cavity((0.0, 0.0, -0.008), (0.016, 0.011, 0.001), R)


def polyline_distance(p: np.ndarray, path: np.ndarray) -> np.ndarray:
    """Distance of each row of p from the polyline (written out here, independently)."""
    best = np.full(len(p), np.inf)
    for a, b in zip(path[:-1], path[1:], strict=True):
        ab = b - a
        u = np.clip((p - a) @ ab / (ab @ ab), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(p - (a + u[:, None] * ab), axis=1))
    return best


def box_sdf(p: np.ndarray, lo, hi, rc) -> np.ndarray:
    c, h = 0.5 * (np.array(lo) + np.array(hi)), 0.5 * (np.array(hi) - np.array(lo)) - rc
    q = np.abs(p - c) - h
    return np.linalg.norm(np.maximum(q, 0), axis=1) + np.minimum(q.max(axis=1), 0) - rc


@pytest.mark.parametrize("layer,stepover", [(0.002, 0.002), (0.0015, 0.001), (0.004, 0.004)])
def test_path_sweeps_the_cavity_and_nothing_more(layer, stepover):
    """The balls along the path stay inside the cavity (open at its top), and they reach
    every cavity point deeper than the scallop left between passes and layers."""
    path = np.array(cut_path(CAV, R, layer, stepover, 0.004))
    open_top = (CAV.hi_m[0], CAV.hi_m[1], 1.0)
    assert (box_sdf(path, CAV.lo_m, open_top, R) + R).max() <= 1e-9
    rng = np.random.default_rng(3)
    pts = rng.uniform(CAV.lo_m, CAV.hi_m, (6000, 3))
    sdf = box_sdf(pts, CAV.lo_m, CAV.hi_m, R)
    cusp = max(R - math.sqrt(R * R - (s / 2) ** 2) for s in (layer, stepover))
    deep = pts[sdf < -(cusp + 1e-6)]
    assert len(deep) > 300
    assert polyline_distance(deep, path).max() <= R
    assert path[0][2] == path[-1][2] == pytest.approx(CAV.hi_m[2] + 0.004)


@pytest.mark.parametrize("allowance,finish", [(0.001, 0.001), (0.0005, 0.0015)])
def test_roughing_leaves_the_allowance_and_the_finish_takes_it_off(allowance, finish):
    """Roughing keeps the burr `allowance` inside the walls and floor; every waypoint before
    the finishing pass's first wall contact does; the whole path stays in the cavity and
    reaches every point deeper than the finishing scallop."""
    path = np.array(cut_path(CAV, R, 0.002, 0.002, 0.004, allowance, finish))
    open_top = (CAV.hi_m[0], CAV.hi_m[1], 1.0)
    clear = box_sdf(path, CAV.lo_m, open_top, R) + R   # <= 0: the ball is inside
    assert clear.max() <= 1e-9
    below_top = path[:, 2] < CAV.hi_m[2] - 1e-9
    first = int(np.flatnonzero(below_top & (clear > -0.5 * allowance))[0])
    assert first > 10
    assert clear[:first][below_top[:first]].max() <= -allowance + 1e-9
    rng = np.random.default_rng(4)
    pts = rng.uniform(CAV.lo_m, CAV.hi_m, (6000, 3))
    cusp = R - math.sqrt(R * R - (finish / 2) ** 2)
    deep = pts[box_sdf(pts, CAV.lo_m, CAV.hi_m, R) < -(cusp + 1e-6)]
    assert polyline_distance(deep, path).max() <= R
    # Without finishing the same layers leave a scallop of the roughing step-over, deeper.
    rough = np.array(cut_path(CAV, R, 0.002, 0.002, 0.004))
    assert polyline_distance(deep, rough).max() > R + 0.5 * cusp


@pytest.mark.parametrize("allowance", [0.0, 0.001])
def test_path_never_plunges_below_the_cavity_top(allowance):
    """Every descending segment on which the ball reaches below the cavity's top (where the
    bone is) is a ramp, at most 1 down for 2 across: a vertical plunge meets the bone along
    the arm's stiffest axis and drove the force loop into a period-2 oscillation."""
    path = np.array(cut_path(CAV, R, 0.002, 0.003, 0.004, allowance, 0.0015))
    top = CAV.hi_m[2]
    checked = 0
    for a, b in zip(path[:-1], path[1:], strict=True):
        drop = a[2] - b[2]
        if drop > 1e-12 and b[2] - R < top - 1e-12:
            across = float(np.hypot(b[0] - a[0], b[1] - a[1]))
            assert drop <= 0.5 * across, (a, b)
            checked += 1
    assert checked >= 3


@pytest.mark.parametrize("allowance", [0.0, 0.001])
def test_vertical_moves_only_above_the_cavity_top(allowance):
    """Straight up or down is the arm's stiffest direction, the warp's slowest: the path moves
    vertically only above the cavity's top (the first descent and the last rise, clear of the
    bone); the finish climbs its contours and ends at the top instead of rising through the
    cavity."""
    path = np.array(cut_path(CAV, R, 0.002, 0.003, 0.004, allowance, 0.0015))
    top = CAV.hi_m[2]
    d = np.diff(path, axis=0)
    vertical = np.hypot(d[:, 0], d[:, 1]) < 1e-12
    assert vertical.sum() >= 2
    low = np.minimum(path[:-1, 2], path[1:, 2])
    if allowance > 0.0:
        assert (low[vertical] >= top - 1e-12).all()
    else:  # the single roughing path rises from its floor
        assert (low[vertical][:-1] >= top - 1e-12).all()


def test_path_needs_the_burr_radius_corners():
    with pytest.raises(ValueError, match="corner_radius_m"):
        cut_path(replace(CAV, corner_radius_m=0.004), R, 0.002, 0.002, 0.004)


def test_sdf_matches_a_box_and_its_rounded_corner():
    assert CAV.sdf((0.008, 0.005, -0.008)) == pytest.approx(0.0)       # floor
    assert CAV.sdf((0.008, 0.005, -0.004)) == pytest.approx(-0.004)
    # A corner of the floor: the rounding sphere centred R in from both faces.
    assert CAV.sdf((0.0, 0.0, -0.008)) == pytest.approx(R * math.sqrt(3) - R)
    # Open upwards: the wall continues above the top, with no rounding there.
    assert CAV.sdf((0.0, 0.005, 0.001)) == pytest.approx(0.0)
    assert CAV.sdf((-0.001, 0.005, 0.02)) == pytest.approx(0.001)


# The cutter on the nominal arm, with the plant's joint travel (the system derives both).
PC_CFG = PcConfig(kin=kin.KinematicParams(tool_offset_m=(0.0, 0.0, 0.28)),
                  joint_limits=((-2.6, 2.6), (-2.5, 2.5), (0.2, 0.6), (-4.7, 4.7), (-1.7, 1.7)))


class Ctx:
    """The part of `VerbContext` the mill verb uses, run like the PC's loop."""

    def __init__(self, q0) -> None:
        self.cfg = PC_CFG
        self.kin = PC_CFG.kin  # the PC's run-time kinematics (calibration may replace it)
        self.hal = FakeBoardHal()
        self.dt_s = 0.0182
        self.q_cmd = self.q_next = tuple(q0)
        self.force_n = (0.5, -0.3, -8.8, 0.0, 0.0, 0.0)  # tool weight and offsets at rest
        self.spindle_rpm = 0.0


def start_pose() -> tuple[tuple[float, ...], CtPose]:
    pose = CtPose(translation_m=(0.55, -0.005, 0.09))
    first = pose.apply(path_of(CAV, MillSettings())[0])
    return (*first, math.pi / 2, 0.0), pose


def run(settings: MillSettings, force=lambda ctx: 0.0, ticks=20000):
    """Drive the verb; `force(ctx)` is the cutting-force magnitude added to the tare."""
    target, pose = start_pose()
    ctx = Ctx(kin.ik(target, PC_CFG.kin, (0.0, 1.2, 0.3, 0.0, 0.0)))
    verb = MillVerb(MillCavity(CAV, pose, settings, math.pi / 2))
    assert verb.start(ctx), verb.reason
    tare = ctx.force_n
    log = []
    for _ in range(ticks):
        f = force(ctx)
        ctx.force_n = (tare[0] + f, *tare[1:])
        ctx.q_next = ctx.q_cmd
        done = verb.step(ctx)
        ctx.q_cmd = ctx.q_next
        log.append((kin.fk(ctx.q_cmd, ctx.kin)[:3], ctx.spindle_rpm))
        if done:
            return verb, ctx, log
    raise AssertionError("the verb did not finish")


def test_spindle_up_to_speed_before_the_burr_moves_and_off_at_the_end():
    s = MillSettings(spinup_s=0.5)
    verb, ctx, log = run(s)
    assert verb.ok
    p = np.array([q for q, _ in log])
    moved = np.flatnonzero(np.linalg.norm(p - p[0], axis=1) > 1e-7)
    first_move_s = (moved[0] + 1) * ctx.dt_s
    assert first_move_s > s.spinup_s
    assert all(rpm == s.spindle_rpm for _, rpm in log[:-1])
    assert ctx.spindle_rpm == 0.0
    verb2 = MillVerb(verb.command)
    ctx.spindle_rpm = 30000.0
    verb2.abort(ctx)
    assert ctx.spindle_rpm == 0.0


@pytest.mark.parametrize("fcv", [True, False])
def test_set_points_follow_the_path_forward_within_the_acceleration_limit(fcv):
    """Under a bone-like force (proportional to speed, harder in a slab), the commanded tip
    stays on the planned polyline, never moves back along it, its speed stays within the
    speed planned for the segment it is on, and changes per tick by at most the acceleration
    limit (twice with fcv: plan and warp can add)."""
    s = MillSettings(fcv=fcv, spinup_s=0.0)
    _, pose = start_pose()
    speed = {"v": 0.0, "last": None}

    def bone(ctx):
        p = np.array(kin.fk(ctx.q_cmd, ctx.kin)[:3])
        if speed["last"] is not None:
            speed["v"] = float(np.linalg.norm(p - speed["last"])) / ctx.dt_s
        speed["last"] = p
        hard = 6000.0 if p[2] > 0.09 - 0.001 else 1500.0
        return hard * speed["v"] * 0.6

    verb, ctx, log = run(s, bone)
    p = np.array([q for q, _ in log])
    path = np.array([pose.apply(c) for c in path_of(CAV, s)])
    assert polyline_distance(p, path).max() < 1e-6
    # Progress along the path: the first segment, from the current one on, the set-point
    # lies on.
    lengths = np.linalg.norm(np.diff(path, axis=0), axis=1)
    prog, on, k = [], [], 0
    for q in p:
        for j in range(k, min(k + 3, len(lengths))):
            seg = path[j + 1] - path[j]
            u = float(np.clip((q - path[j]) @ seg / (seg @ seg), 0.0, 1.0))
            if np.linalg.norm(path[j] + u * seg - q) < 1e-7:
                k = j
                break
        else:
            raise AssertionError(f"set-point {q} is off the path")
        prog.append(lengths[:k].sum() + u * lengths[k])
        on.append(k)
    assert np.diff(prog).min() >= -1e-9
    v_seg = np.array([segment_gains(s, ctx.dt_s, tuple(b - a)).v_m_s
                      for a, b in zip(path[:-1], path[1:], strict=True)])
    v = np.linalg.norm(np.diff(p, axis=0), axis=1) / ctx.dt_s
    # A tick that crosses a waypoint moves on two segments: the faster one's bound.
    bound = np.maximum(v_seg[on[:-1]], v_seg[on[1:]])
    assert (v <= bound * (1 + 1e-6)).all()
    if fcv:
        assert v_seg.max() > 5.0 * v_seg.min()  # lateral lines run faster than the descents
    assert np.abs(np.diff(v)).max() <= (2 if fcv else 1) * s.a_max_m_s2 * ctx.dt_s * 1.01


def test_each_segment_is_planned_for_the_stiffness_along_it():
    """The verb's gains per segment are those derived for |K d| of the segment's direction:
    a line along x, the slower one along y, the slow vertical descent; the `mill_plan` event
    reports the slowest (stiffest) segment's gains and the fastest speed.  Setting the
    stiffness changes them."""
    s = MillSettings(spinup_s=0.0)
    target, pose = start_pose()
    ctx = Ctx(kin.ik(target, PC_CFG.kin, (0.0, 1.2, 0.3, 0.0, 0.0)))
    verb = MillVerb(MillCavity(CAV, pose, s, math.pi / 2))
    assert verb.start(ctx), verb.reason
    ends = [verb.from_pose, *verb.poses]
    assert len(verb.gains) == len(verb.poses)
    for g, a, b in zip(verb.gains, ends[:-1], ends[1:], strict=True):
        d = np.array(b[:3]) - np.array(a[:3])
        n = float(np.linalg.norm(d))
        k = (float(np.linalg.norm(np.array(s.tool_stiffness_n_per_m) * d / n)) if n > 1e-12
             else max(s.tool_stiffness_n_per_m))
        expect = derive_gains(WarpLimits(s.max_force_n, k, ctx.dt_s, s.v_max_m_s,
                                         s.a_max_m_s2))
        assert g == expect
    kx, ky, kz = s.tool_stiffness_n_per_m
    along = {axis: derive_gains(WarpLimits(s.max_force_n, k, ctx.dt_s, s.v_max_m_s,
                                           s.a_max_m_s2)).v_m_s
             for axis, k in zip("xyz", (kx, ky, kz), strict=True)}
    assert along["z"] < along["x"] <= along["y"]
    plan = next(d for kind, d in ctx.hal.reports if kind == "mill_plan")
    assert plan["v_m_s"] == min(g.v_m_s for g in verb.gains) == pytest.approx(along["z"])
    assert plan["v_fastest_m_s"] == max(g.v_m_s for g in verb.gains)
    stiffer = MillVerb(MillCavity(CAV, pose, replace(s, tool_stiffness_n_per_m=(
        2 * kx, 2 * ky, 2 * kz)), math.pi / 2))
    assert stiffer.start(ctx)
    assert all(a.v_m_s <= b.v_m_s for a, b in zip(stiffer.gains, verb.gains, strict=True))
    assert stiffer.gains[0].v_m_s < verb.gains[0].v_m_s


def test_constant_feed_is_for_the_hardest_bone():
    s = MillSettings(fcv=False, max_force_n=30.0, hardest_bone_n_s_per_m=6000.0,
                     feed_margin=0.8)
    for d in ((1.0, 0.0, 0.0), (0.0, 0.0, -1.0)):  # whatever the direction
        assert segment_gains(s, 0.0182, d).v_m_s == pytest.approx(0.8 * 30.0 / 6000.0)


def test_unreachable_cavity_is_rejected_before_moving():
    _, pose = start_pose()
    far = CtPose(translation_m=(1.5, 0.0, 0.09))
    ctx = Ctx((0.0, 1.2, 0.3, 0.0, 0.0))
    verb = MillVerb(MillCavity(CAV, far, MillSettings(), 0.0))
    assert not verb.start(ctx)
    assert "unreachable" in verb.reason
    tilted = CtPose(rotation=((1, 0, 0), (0, 0, -1), (0, 1, 0)), translation_m=pose.translation_m)
    assert not MillVerb(MillCavity(CAV, tilted, MillSettings(), 0.0)).start(ctx)


def servoing_world():
    """A PC world (test_fw_pc.World) powered and servoing at a pose from which the test
    cavity is reachable; returns the world and the tool point (x, y, z) it holds."""
    from test_fw_pc import World, _ready

    from firmware.commands import ServoOn

    cfg = replace(PC_CFG, joint_limits=((-2.6, 2.6), (-2.6, 2.6), (-0.3, 0.05), (-4.7, 4.7),
                                        (-1.7, 1.7)))
    w = World(cfg, q0=(0.3, 1.2, -0.1, 0.0, 0.0))
    _ready(w)
    w.power = True
    w.pc_hal.pendant.append(ServoOn())
    for _ in range(10):
        w.tick()
    return w, tuple(kin.fk(tuple(w.q_actual), cfg.kin)[:3])


def test_pause_while_milling_stops_the_spindle_on_the_wire():
    """The SP's force pause mid-cut: the PC stops the mill verb (kept for the recovery) and
    the spindle speed it sends to ACC 3 drops to zero at once (what ACC 3 receives, not a
    firmware variable)."""
    from firmware import canmatrix as cm

    w, (x, y, z) = servoing_world()
    first = path_of(CAV, MillSettings())[0]
    pose = CtPose(translation_m=(x - first[0], y - first[1], z - first[2]))
    w.pc_hal.pendant.append(MillCavity(CAV, pose, MillSettings(spinup_s=0.2), 0.0))
    sp_codec = cm.message("ACC3_SETPOINT").codec

    def spindle_on_wire() -> float:
        frames = [d for i, d in w.pc_hal.sent if i == cm.RPDO_BASE[0] + cm.NODE_ACC3]
        return sp_codec.unpack(frames[-1])[1] * cm.RPM_SCALE

    for _ in range(40):
        w.tick()
    assert w.pc.verb is not None and w.pc.verb.name == "mill"
    assert spindle_on_wire() == pytest.approx(30000.0)
    w.sp_running = False
    for _ in range(3):  # a hard push on the tool: the SP raises its pause flag
        for _ in range(18):
            w.t += 1_000_000
            w.sp.on_sample((0, 0, 600, 0, 0, 0))  # 59 N: above pause, below stop
        w.tick()
    assert w.pc.state == "paused"
    # the mill verb is kept for the recovery (firmware.recovery), no longer running
    assert "motion_interrupted" in w.kinds() and w.pc.recovery.interrupted.verb.name == "mill"
    assert w.pc.verb is None or w.pc.verb.name == "back_off"
    assert spindle_on_wire() == 0.0


def test_without_a_pose_the_verb_mills_with_the_registration_the_pc_found():
    """No CtPose: the path is placed by the PC's registration from the pins (a slightly
    tilted, turned femur), each waypoint R p + t written out here; no registration: refused."""
    from firmware.memory import PcMemory
    from firmware.registration import register_points

    _, pose = start_pose()
    ctx = Ctx((0.0, 1.2, 0.3, 0.0, 0.0))
    ctx.memory = PcMemory()
    verb = MillVerb(MillCavity(CAV, None, MillSettings(), 0.0))
    assert not verb.start(ctx) and "registration" in verb.reason
    a, b = 0.2, 0.05                      # yaw, then a lean about x (rad)
    rz = np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])
    rx = np.array([[1, 0, 0], [0, math.cos(b), -math.sin(b)], [0, math.sin(b), math.cos(b)]])
    rot, t = rz @ rx, np.asarray(pose.translation_m)
    ct = np.array([(-0.03, -0.04, 0.005), (0.03, 0.0, 0.005), (-0.03, 0.04, 0.005)])
    ctx.memory.registration = register_points(ct, ct @ rot.T + t)
    verb = MillVerb(MillCavity(CAV, None, MillSettings(), 0.0))
    assert verb.start(ctx), verb.reason
    want = np.asarray(path_of(CAV, MillSettings())) @ rot.T + t
    np.testing.assert_allclose(np.asarray(verb.poses)[:, :3], want, atol=1e-12)
    lean = np.array([[1, 0, 0], [0, math.cos(0.4), -math.sin(0.4)],
                     [0, math.sin(0.4), math.cos(0.4)]])
    ctx.memory.registration = register_points(ct, ct @ lean.T + t)
    verb = MillVerb(MillCavity(CAV, None, MillSettings(), 0.0))
    assert not verb.start(ctx) and "leans" in verb.reason
