"""The PC as NMT master next to a second master, and the PC honouring its own NMT state
(docs/canopen.md), with the ideal-ACC world of test_fw_pc."""

from __future__ import annotations

from test_fw_pc import World, _ready

from firmware import canmatrix as cm
from firmware.canopen import nmt_frame
from firmware.commands import FaultReset, ServoOn


def _servo_world() -> tuple[World, dict[int, int]]:
    w = World()
    states = w.heartbeat_state  # heartbeats as the test wants them
    _ready(w)
    w.power = True
    w.pc_hal.pendant.append(ServoOn())
    for _ in range(5):
        w.tick()
    assert w.pc.servo_on
    return w, states


def _nmt_sent(w: World) -> list[bytes]:
    return [d for i, d in w.pc_hal.sent if i == cm.NMT_ID]


def _reports(w: World, kind: str) -> list[dict]:
    return [d for k, d in w.pc_hal.reports if k == kind]


def test_node_stopped_by_another_master_waits_for_fault_reset() -> None:
    w, states = _servo_world()
    states[2] = cm.STATE_STOPPED
    w.tick()
    assert _reports(w, "node_state")[-1]["state"] == "Stopped"
    assert w.pc.state == "fault" and not w.pc.servo_on
    assert _reports(w, "fault")[-1]["reason"] == "node_not_operational"
    for _ in range(10):
        assert _nmt_sent(w) == []  # the PC does not command it back on its own
        w.tick()
    w.pc_hal.pendant.append(FaultReset())
    ids = w.tick()
    assert cm.NMT_ID in ids and bytes([cm.NMT_START, 2]) in _nmt_sent(w)
    assert _reports(w, "nmt_restart")[-1] == {"node": 2, "name": "ACC2", "reason": "fault_reset"}


def test_rebooted_node_faults_then_is_restarted() -> None:
    w, states = _servo_world()
    states[3] = cm.STATE_BOOTUP
    w.tick()
    del states[3]
    assert _reports(w, "node_reboot")[-1]["node"] == 3
    assert _reports(w, "fault")[-1]["reason"] == "node_reboot"
    # Started again in the same tick, after the fault turned the servo off.
    assert _nmt_sent(w) == [bytes([cm.NMT_START, 3])]
    assert _reports(w, "nmt_restart")[-1]["reason"] == "rebooted"
    w.tick()
    assert _nmt_sent(w) == []


def test_pc_honours_its_own_nmt_state() -> None:
    w, _states = _servo_world()
    w.pc.on_frame(cm.NMT_ID, nmt_frame(cm.NMT_STOP, cm.NODE_PC))
    sent: list[int] = []
    for _ in range(12):  # 218 ms: two heartbeat periods
        sent += w.tick()
    # Stopped: no SYNC, no PDO, only its heartbeat (state 4)
    assert set(sent) == {0x705}
    assert all(d == bytes([cm.STATE_STOPPED]) for i, d in w.pc_hal.sent if i == 0x705)
    assert _reports(w, "fault")[-1]["reason"] == "nmt_not_operational"
    w.pc.on_frame(cm.NMT_ID, nmt_frame(cm.NMT_PREOP, cm.NODE_PC))
    ids = w.tick()
    assert ids[0] == cm.SYNC_ID and not [i for i in ids if 0x200 < i < 0x400]
    w.pc.on_frame(cm.NMT_ID, nmt_frame(cm.NMT_START, 0))
    ids = w.tick()
    assert ids[0] == cm.SYNC_ID and ids[1:4] == [0x201, 0x202, 0x203]


def test_pc_reset_node_is_silent_for_its_boot_time() -> None:
    w, _states = _servo_world()
    t0 = w.t
    w.pc.on_frame(cm.NMT_ID, nmt_frame(cm.NMT_RESET_NODE, cm.NODE_PC))
    first_tx = None
    for _ in range(10):
        ids = w.tick()
        if ids and first_tx is None:
            first_tx = (w.t, list(w.pc_hal.sent))
    assert first_tx is not None
    t, sent = first_tx
    # the boot-up comes at the first tick after the reset's boot time, and first
    assert sent[0] == (0x705, b"\x00")
    boot_ns = w.pc.nmt.reset_node_ns
    assert t0 + boot_ns <= t < t0 + boot_ns + w.pc.cfg.period_ns
