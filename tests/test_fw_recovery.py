"""PC recovery after a force pause (firmware.recovery), against the real SP firmware, ideal echo
ACCs and a spring wall computed in the test (no SimPy)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_fw_pc import World, _ready

from firmware import canmatrix as cm
from firmware import dpm_map as dm
from firmware import kinematics as kin
from firmware.commands import ClearPause, MoveLinear, ServoOn, SetPauseThreshold, Spindle
from firmware.pc import PcConfig
from firmware.recovery import Recover, RecoveryConfig

LSB_V = 10.0 / 2048
GAIN_N_PER_V = 20.0  # SafetyConfig default force gain
WALL_K_N_PER_M = 2.0e4


class Wall:
    """A plane y = y_wall the tool point cannot pass without a spring force k * depth (+y)."""

    def __init__(self, w: World, y_wall: float, k: float = WALL_K_N_PER_M) -> None:
        self.w, self.y, self.k = w, y_wall, k
        self.present = True
        self.flip = False  # sensor wiring fault: the force channels read inverted
        w.sp_counts = self.counts  # every sample of World.tick reads the wall

    def force_base(self) -> np.ndarray:
        p = kin.fk(tuple(self.w.q_actual), self.w.pc.cfg.kin)
        depth = self.y - p[1]
        return np.array([0.0, self.k * depth if self.present and depth > 0 else 0.0, 0.0])

    def counts(self) -> tuple[int, ...]:
        r = kin.fk_rotation(tuple(self.w.q_actual), self.w.pc.cfg.kin)
        f = r.T @ self.force_base()  # the reading: external load, flange frame
        if self.flip:
            f = -f
        return tuple(round(v / GAIN_N_PER_V / LSB_V) for v in f) + (0, 0, 0)


def _setup(pc_cfg: PcConfig | None = None) -> tuple[World, Wall, tuple, tuple]:
    w = World(pc_cfg)
    _ready(w)
    w.power = True
    w.pc_hal.pendant.append(ServoOn())
    for _ in range(5):
        w.tick()
    p0 = kin.fk(tuple(w.q_actual), w.pc.cfg.kin)
    goal = (p0[0], p0[1] - 0.03, p0[2], p0[3], p0[4])
    wall = Wall(w, p0[1] - 0.01)
    return w, wall, p0, goal


def _run_until(w: World, cond, n: int = 2000) -> int:
    for k in range(n):
        w.tick()
        if cond():
            return k
    raise AssertionError("condition not reached")


def _setpoint_frames(w: World) -> dict[int, bytes]:
    return {i: d for i, d in w.pc_hal.sent if i - cm.RPDO_BASE[0] in (1, 2, 3)}


def _axes(frames: dict[int, bytes]) -> list[tuple[int, ...]]:
    """The joint fields of the three set-point frames (the spindle field left out)."""
    out = []
    for n in (1, 2, 3):
        raw = cm.message(f"ACC{n}_SETPOINT").codec.unpack(frames[cm.RPDO_BASE[0] + n])
        out.append(tuple(r for r, (_a, k) in zip(raw, cm.ACC_CHANNELS[n], strict=True)
                         if k != "rpm"))
    return out


def test_pause_freezes_setpoints_and_turns_the_cutter_off_in_the_first_tick() -> None:
    w, wall, _p0, goal = _setup()
    w.pc_hal.pendant += [Spindle(rpm=20000.0), MoveLinear(goal, 0.02)]
    history = []
    while True:
        paused_before = w.sp.pause
        w.tick()  # the SP's samples of this period, then the PC's RT tick
        frames = _setpoint_frames(w)
        history.append(frames)
        if w.sp.pause and not paused_before:
            break
    spindle = cm.message("ACC3_SETPOINT").codec.unpack(frames[cm.RPDO_BASE[0] + 3])[1]
    before = cm.message("ACC3_SETPOINT").codec.unpack(history[-2][cm.RPDO_BASE[0] + 3])[1]
    assert before * cm.RPM_SCALE == pytest.approx(20000.0) and spindle == 0  # cutter off
    assert _axes(frames) == _axes(history[-2])  # set-points no longer change ...
    assert _axes(history[-2]) != _axes(history[-3])  # ... they did the tick before
    assert w.pc.state == "paused"


def test_backoff_with_the_check_off_then_kind_1_continues_to_the_destination() -> None:
    w, wall, _p0, goal = _setup()
    w.pc_hal.pendant.append(MoveLinear(goal, 0.02))
    _run_until(w, lambda: w.pc.state == "paused")
    it = w.pc.recovery.interrupted
    assert it is not None and it.verb.name == "move_linear"
    f_pause = np.linalg.norm(wall.force_base())
    assert f_pause > w.pc.cfg.pause_threshold_n
    checks, forces = [], []
    _run_until(w, lambda: (checks.append(w.dpm.mem[dm.PC_CONTROL] & dm.CONTROL_PAUSE_CHECK),
                           forces.append(np.linalg.norm(wall.force_base())),
                           "backoff_done" in w.kinds())[-1])
    assert 0 in checks  # the check was off during the back-off ...
    assert forces[-1] < 0.5 * w.pc.cfg.pause_threshold_n  # ... which reduced the force
    _run_until(w, lambda: w.pc.verb is None)
    assert w.dpm.mem[dm.PC_CONTROL] & dm.CONTROL_PAUSE_CHECK  # re-instated
    assert not w.sp.pause and w.pc.state == "paused"  # waits for the operator
    back = kin.fk(tuple(w.q_actual), w.pc.cfg.kin)
    assert back[1] > it.pose[1]  # moved back, away from the wall (+y)
    wall.present = False  # the operator corrected the problem
    w.setpoints_log.clear()
    w.pc_hal.pendant.append(Recover(1))
    _run_until(w, lambda: "recovery_done" in w.kinds())
    tips = np.array([kin.fk(q, w.pc.cfg.kin)[:3] for q in w.setpoints_log])
    # returned to the interruption point, then on to the destination along the line
    assert np.min(np.linalg.norm(tips - np.array(it.pose[:3]), axis=1)) < 1e-6
    assert kin.fk(tuple(w.q_actual), w.pc.cfg.kin) == pytest.approx(goal, abs=2e-6)
    assert w.pc.recovery.interrupted is None


def test_a_command_waiting_when_the_pause_comes_is_dropped_not_left_blocking() -> None:
    """A move typed in the tick the pause is seen never starts: the PC drops it (the pause
    report counts it) instead of keeping it queued for the servo state, where it would hold
    the operator's ClearPause behind it for good."""
    w, wall, p0, goal = _setup()
    wall.y = p0[1] + 0.003  # the tool already 3 mm into the wall: 60 N
    w.pc_hal.pendant.append(MoveLinear(goal, 0.02))
    w.pc_hal.pendant.append(SetPauseThreshold(44.5))  # a command a paused PC takes
    w.tick()
    assert w.pc.state == "paused"
    assert [d["flushed"] for k, d in w.pc_hal.reports if k == "pause"] == [1]
    # the console shows the dropped move refused; the threshold command stays queued and
    # runs after the automatic back-off
    assert [(d["command"], d["reason"]) for k, d in w.pc_hal.reports
            if k == "command_rejected"] == [("MoveLinear", "paused")]
    _run_until(w, lambda: any(k == "verb_done" and d["verb"] == "set_pause_threshold"
                              for k, d in w.pc_hal.reports))
    assert "backoff_done" in w.kinds()
    # a move typed while paused is refused too, instead of holding the ClearPause behind it
    w.pc_hal.pendant.append(MoveLinear(goal, 0.02))
    w.tick()
    assert [d["command"] for k, d in w.pc_hal.reports
            if k == "command_rejected"] == ["MoveLinear", "MoveLinear"]
    w.pc_hal.pendant.append(ClearPause())
    _run_until(w, lambda: w.pc.state == "servo", n=50)
    assert "move_linear" not in [d["verb"] for k, d in w.pc_hal.reports if k == "verb_start"]


def test_interruption_point_is_where_the_tool_was_measured() -> None:
    """The set-point leads the newest measured position (latched at the previous SYNC): the
    interruption is the path point at the measured position, not the frozen set-point."""
    w, wall, _p0, goal = _setup()
    w.pc_hal.pendant.append(MoveLinear(goal, 0.02))
    while w.pc.state != "paused":
        q_meas = w.pc.q_meas  # what the PC knows when its next tick starts
        w.tick()
    it = w.pc.recovery.interrupted
    meas = kin.fk(q_meas, w.pc.cfg.kin)
    cmd_pose = kin.fk(w.pc.q_cmd, w.pc.cfg.kin)
    assert math.dist(it.pose[:3], meas[:3]) < 1e-5
    assert math.dist(cmd_pose[:3], meas[:3]) > 1e-4


def test_clear_pause_is_refused_while_the_force_is_above_the_threshold() -> None:
    cfg = PcConfig(recovery=RecoveryConfig(backoff_max_m=1e-5))  # a back-off that cannot help
    w, wall, _p0, goal = _setup(cfg)
    w.pc_hal.pendant.append(MoveLinear(goal, 0.02))
    _run_until(w, lambda: "backoff_failed" in w.kinds())
    assert np.linalg.norm(wall.force_base()) > w.pc.cfg.pause_threshold_n
    w.pc_hal.pendant.append(ClearPause())
    _run_until(w, lambda: "clear_pause_refused" in w.kinds())
    reason = [d for k, d in w.pc_hal.reports if k == "clear_pause_refused"][0]["reason"]
    assert "above the pause threshold" in reason
    for _ in range(3):
        w.tick()
    assert w.sp.pause and w.pc.state == "paused"
    failed = [d for k, d in w.pc_hal.reports if k == "verb_failed"]
    assert failed[-1]["verb"] == "clear_pause"
    w.pc_hal.pendant.append(Recover(1))  # a recovery needs the pause cleared as well
    _run_until(w, lambda: "command_rejected" in w.kinds())
    wall.present = False  # force gone: now the pause clears
    w.pc_hal.pendant.append(ClearPause())
    _run_until(w, lambda: w.pc.state == "servo")
    w.tick()
    assert not w.sp.pause


def test_a_backoff_that_raises_the_force_is_caught_by_the_stop_threshold() -> None:
    """A wiring fault inverts the force channels (the magnitude, and so the pause, are
    unchanged): the back-off drives into the wall with the pause check off; the SP's own
    stop threshold drops the relay permit."""
    w, wall, _p0, goal = _setup()
    wall.flip = True
    w.pc_hal.pendant.append(MoveLinear(goal, 0.02))
    _run_until(w, lambda: w.pc.state == "paused")
    f_pause = np.linalg.norm(wall.force_base())
    forces, checks = [], []
    k = _run_until(w, lambda: (forces.append(np.linalg.norm(wall.force_base())),
                               checks.append(w.dpm.mem[dm.PC_CONTROL] & dm.CONTROL_PAUSE_CHECK),
                               w.permit is False)[-1], n=400)
    # the back-off raised the force past the stop threshold (the SP sampled it there)
    assert forces[-2] >= w.sp_cfg.stop_threshold_n > f_pause
    assert "force_stop" in [kind for kind, _ in w.sp_hal.reports]
    assert checks[-2] == 0  # the pause check was off while the force rose
    assert w.dpm.mem[dm.PC_CONTROL] & dm.CONTROL_PAUSE_CHECK  # the aborted back-off re-armed it
    assert k < 200


def test_recover_is_rejected_without_an_interrupted_motion() -> None:
    w, _wall, _p0, _goal = _setup()
    w.pc_hal.pendant.append(Recover(1))
    _run_until(w, lambda: "command_rejected" in w.kinds())
    w.pc_hal.pendant.append(Recover(4))
    for _ in range(2):
        w.tick()
    assert [d["reason"] for k, d in w.pc_hal.reports if k == "command_rejected"] == [
        "no interrupted motion to recover", "recovery kind must be one of (1, 2, 3), got 4"]


def test_a_paused_mill_resumes_with_kind_1_and_finishes_its_path() -> None:
    """A verb without a path parameter (`mill` keeps its own progress) resumes from its
    frozen set-point: the cutter spins up again and the remaining path is milled."""
    from test_fw_milling import CAV, R, servoing_world

    from firmware.cutpath import CtPose, cut_path
    from firmware.milling import MillCavity, MillSettings

    w, (x, y, z) = servoing_world()
    pts = cut_path(CAV, R, 0.002, 0.002, 0.004)
    pose = CtPose(translation_m=(x - pts[0][0], y - pts[0][1], z - pts[0][2]))
    roughing_only = MillSettings(spinup_s=0.2, finish_allowance_m=0.0, layer_depth_m=0.002,
                                 stepover_m=0.002)  # the path above
    w.pc_hal.pendant.append(MillCavity(CAV, pose, roughing_only, 0.0))
    for _ in range(60):
        w.tick()
    assert w.pc.verb is not None and w.pc.verb.name == "mill"
    w.sp_running = False
    for _ in range(2):  # a push on the tool: the SP raises its pause flag
        for _ in range(18):
            w.t += 1_000_000
            w.sp.on_sample((0, 0, 600, 0, 0, 0))  # 59 N
        w.tick()
    assert w.pc.state == "paused"
    w.sp_running = True  # the push is gone (World samples 0 N)
    _run_until(w, lambda: w.pc.verb is None and w.pc.state == "paused", n=400)
    w.pc_hal.pendant.append(Recover(1))
    _run_until(w, lambda: "recovery_done" in w.kinds(), n=20000)
    goal = pose.apply(pts[-1])
    assert kin.fk(tuple(w.q_actual), w.pc.cfg.kin)[:3] == pytest.approx(goal, abs=2e-6)
