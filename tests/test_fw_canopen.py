"""CANopen NMT slave / master state machines with a fake HAL."""

from __future__ import annotations

from fakehal import FakeBoardHal

from firmware import canmatrix as cm
from firmware.canopen import NmtMaster, NmtSlave, nmt_frame

Hal = FakeBoardHal


def test_slave_bootup_states_and_heartbeat_period() -> None:
    hal = Hal()
    s = NmtSlave(2, hal, heartbeat_period_ns=100_000_000)
    s.reset()
    assert hal.sent == [(0x702, b"\x00")]
    assert s.state == cm.STATE_PREOPERATIONAL and not s.operational
    for t in range(0, 1_000_000_001, 1_000_000):  # 1 kHz tick for 1 s
        hal.t = t
        s.tick()
    hbs = [d for i, d in hal.sent[1:] if i == 0x702]
    assert len(hbs) == 10 and set(hbs) == {bytes([cm.STATE_PREOPERATIONAL])}
    assert s.handle_frame(0, nmt_frame(cm.NMT_START, 3))  # other node: no change
    assert not s.operational
    s.handle_frame(0, nmt_frame(cm.NMT_START, 0))
    assert s.operational
    s.handle_frame(0, nmt_frame(cm.NMT_STOP, 2))
    assert s.state == cm.STATE_STOPPED and not s.emcy_allowed
    n_sent = len(hal.sent)
    t_reset = hal.t
    s.handle_frame(0, nmt_frame(cm.NMT_RESET_COMM, 2))
    # Initialising for the boot time: silent and deaf, then the boot-up.
    assert s.state == cm.STATE_BOOTUP and len(hal.sent) == n_sent
    s.handle_frame(0, nmt_frame(cm.NMT_START, 0))
    assert s.state == cm.STATE_BOOTUP
    while hal.t < t_reset + s.reset_comm_ns:
        s.tick()
        assert len(hal.sent) == n_sent
        hal.t += 100_000
    s.tick()
    assert hal.sent[n_sent:] == [(0x702, b"\x00")] and s.state == cm.STATE_PREOPERATIONAL
    assert not s.handle_frame(0x080, b"\x01")


def test_master_starts_after_all_bootups() -> None:
    hal = Hal()
    m = NmtMaster(hal, (1, 2, 3, 4), boot_timeout_ns=2_000_000_000)
    m.reset()
    for n in (1, 2, 3):
        m.handle_frame(0x700 + n, b"\x00")
    assert not m.tick()
    m.handle_frame(0x704, b"\x00")
    assert m.tick() and m.started
    assert hal.sent == [(0, nmt_frame(cm.NMT_START, 0))]
    assert hal.reports[-1][0] == "nmt_start"


def test_master_timeout_late_node_and_lost_node() -> None:
    hal = Hal()
    m = NmtMaster(hal, (1, 2), boot_timeout_ns=1_000_000_000, consumer_timeout_ns=250_000_000)
    m.reset()
    m.handle_frame(0x701, b"\x00")
    hal.t = 999_000_000
    assert not m.tick()
    hal.t = 1_000_000_000
    assert m.tick()
    assert hal.reports[-1] == ("nmt_start", {"booted": [1], "missing": [2]})
    # node 2 boots late: started individually
    m.handle_frame(0x702, b"\x00")
    assert hal.sent[-1] == (0, nmt_frame(cm.NMT_START, 2))
    # node 1 keeps its heartbeat, node 2 falls silent
    for k in range(1, 6):
        hal.t = 1_000_000_000 + k * 100_000_000
        m.handle_frame(0x701, b"\x05")
        m.tick()
    assert m.lost == {2}
    assert [r for r in hal.reports if r[0] == "heartbeat_lost"] == [
        ("heartbeat_lost", {"node": 2, "name": "ACC2"})]
    m.handle_frame(0x702, b"\x05")
    assert m.lost == set() and hal.reports[-1][0] == "heartbeat_restored"
