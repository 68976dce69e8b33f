"""Error frames and ISO 11898-1 fault confinement on the virtual CAN bus.

Expected instants are computed here from the frame format (bits from the string reference in
test_can_bits) and the error-frame layout: flag 6 bits (12 when the other nodes answer a local
error with their own flags), delimiter 8, intermission 3, suspend 8 for a passive transmitter.
"""

from __future__ import annotations

from typing import Any

import simpy
from test_can_bits import ref_stuff, ref_unstuffed

from emulator.can import (
    BUS_OFF,
    DEFAULT_EPOCH_NS,
    ERROR_ACTIVE,
    ERROR_PASSIVE,
    BitError,
    CanBus,
    CorruptFrames,
    Frame,
    SimMessage,
    attach_babbler,
)
from emulator.can.socketcan import (
    CAN_ERR_ACK,
    CAN_ERR_BUSERROR,
    CAN_ERR_BUSOFF,
    CAN_ERR_CNT,
    CAN_ERR_CRTL,
    CAN_ERR_CRTL_ACTIVE,
    CAN_ERR_CRTL_TX_PASSIVE,
    CAN_ERR_CRTL_TX_WARNING,
    CAN_ERR_PROT,
    CAN_ERR_PROT_ACTIVE,
    CAN_ERR_PROT_BIT,
    CAN_ERR_PROT_LOC,
    CAN_ERR_PROT_TX,
    CAN_ERR_RESTARTED,
)

BIT = 1000  # ns at 1 Mbit/s


def ref_len(f: Frame) -> tuple[int, int]:
    """(stuffed SOF..CRC length, bits to end of EOF), from the string reference."""
    n = len(ref_stuff(ref_unstuffed(f.can_id, f.extended, f.rtr, f.dlc, f.data)))
    return n, n + 10


def setup(*names: str) -> tuple[simpy.Environment, CanBus, list[SimMessage], list[Any]]:
    env = simpy.Environment()
    bus = CanBus(env)
    msgs: list[SimMessage] = []
    bus.add_listener(msgs.append)
    states: list[Any] = []
    for n in names:
        bus.attach(n, on_state_change=lambda o, s, t, n=n: states.append((n, o, s, t)))
    return env, bus, msgs, states


def rel(m: SimMessage) -> int:
    return m.timestamp_ns - DEFAULT_EPOCH_NS


def errors(msgs: list[SimMessage], cls: int | None = None) -> list[SimMessage]:
    return [m for m in msgs if m.is_error_frame and (cls is None or m.arbitration_id & cls)]


def test_ack_error_alone_on_bus() -> None:
    env, bus, msgs, states = setup("A")
    a = bus.controllers[0]
    f = Frame(0x123, b"\x11\x22")
    stuffed, _ = ref_len(f)
    a.send(f)
    # Independent schedule: the flag starts at the ACK delimiter (index stuffed + 2).
    expect_err, expect_tec = [], []
    s, tec = 0, 0
    for _ in range(25):
        e = s + (stuffed + 2 + 6 + 8) * BIT
        if tec < 128:
            tec += 8  # active transmitter; passive + ACK error: no increment (ISO exception)
        expect_err.append(e)
        expect_tec.append(tec)
        s = e + (3 + (8 if tec >= 128 else 0)) * BIT
    env.run(until=expect_err[-1] + 1)
    acks = errors(msgs, CAN_ERR_ACK)
    assert [rel(m) for m in acks] == expect_err
    assert [m.data[6] for m in acks] == expect_tec
    for m in acks:
        # error.h: data[2..3] are valid with the PROT class bit; the transmitter saw it.
        assert m.arbitration_id == CAN_ERR_ACK | CAN_ERR_PROT | CAN_ERR_BUSERROR | CAN_ERR_CNT
        assert m.dlc == 8 and m.data[2] == CAN_ERR_PROT_TX
        assert m.data[3] == CAN_ERR_PROT_LOC["ACK"]
    assert a.tec == 128 and a.state == ERROR_PASSIVE
    assert states == [("A", ERROR_ACTIVE, ERROR_PASSIVE, expect_err[15])]
    crtl = errors(msgs, CAN_ERR_CRTL)
    assert [(rel(m), m.data[1]) for m in crtl] == [(expect_err[11], CAN_ERR_CRTL_TX_WARNING),
                                                   (expect_err[15], CAN_ERR_CRTL_TX_PASSIVE)]
    # A second node arrives: the next attempt is acknowledged.
    got: list[int] = []
    bus.attach("B", on_receive=lambda fr, t: got.append(t))
    env.run(until=expect_err[-1] + 400 * BIT)
    s_next = expect_err[-1] + 11 * BIT
    assert got == [s_next + (stuffed + 10) * BIT]
    assert a.tec == 127 and a.state == ERROR_ACTIVE and a.pending == 0


def corrupt_schedule(k: int, count: int, flag: int) -> tuple[list[int], int]:
    """End-of-delimiter instants of ``count`` consecutive failing attempts from t=0."""
    ends, s, tec = [], 0, 0
    for _ in range(count):
        e = s + (k + 1 + flag + 8) * BIT
        tec += 8
        ends.append(e)
        s = e + (3 + (8 if tec >= 128 else 0)) * BIT
    return ends, s


def test_bus_off_and_recovery_on_idle_bus() -> None:
    env, bus, msgs, states = setup("A", "B")
    a, b = bus.controllers
    got: list[tuple[Frame, int]] = []
    b.on_receive = lambda fr, t: got.append((fr, t))
    bus.add_hook(CorruptFrames(32, bit=20, detector="tx", tx_name="A"))
    f = Frame(0x100, b"\x42")
    a.send(f)
    ends, _ = corrupt_schedule(20, 32, flag=12)
    env.run(until=ends[31] + 1)
    assert a.state == BUS_OFF and a.tec == 256 and b.rec == 32
    assert not a.send(Frame(0x101, b""))
    t_rec = ends[31] - 8 * BIT + 128 * 11 * BIT  # 1408 recessive bits from the flag's end
    env.run(until=t_rec + 200 * BIT)
    assert states == [("A", ERROR_ACTIVE, ERROR_PASSIVE, ends[15]),
                      ("A", ERROR_PASSIVE, BUS_OFF, ends[31]),
                      ("A", BUS_OFF, ERROR_ACTIVE, t_rec)]
    _, eof = ref_len(f)
    assert got == [(f, t_rec + eof * BIT)]  # the held frame goes out at once
    assert (a.tec, a.rec, b.rec) == (0, 0, 31)
    prot = errors(msgs, CAN_ERR_PROT)
    assert [rel(m) for m in prot] == ends
    m = prot[0]
    assert m.arbitration_id == CAN_ERR_PROT | CAN_ERR_BUSERROR | CAN_ERR_CNT
    assert m.data[2] == CAN_ERR_PROT_BIT | CAN_ERR_PROT_TX | CAN_ERR_PROT_ACTIVE
    # 0x100: SOF 0, id 00100000000, RTR/IDE/r0 000, DLC 0001 -> two stuff bits in the 14-bit
    # dominant run, so wire bit 20 is the last DLC bit.
    assert m.data[3] == CAN_ERR_PROT_LOC["DLC"]
    assert m.data[6] == 8 and m.data[7] == 0
    boff = [m for m in errors(msgs) if m.arbitration_id & CAN_ERR_BUSOFF]
    assert [rel(m) for m in boff] == [ends[31]]
    restarted = [m for m in errors(msgs) if m.arbitration_id == CAN_ERR_RESTARTED]
    assert [rel(m) for m in restarted] == [t_rec]


def test_bus_off_recovery_counts_frame_end_sequences() -> None:
    """On a busy bus each frame end (ACK delimiter + EOF + IFS = 11 bits) is one sequence."""
    env, bus, msgs, states = setup("A", "C")
    a = bus.controllers[0]
    bus.add_hook(CorruptFrames(32, bit=20, detector="tx", tx_name="A"))
    fa = Frame(0x100, b"\x42")
    a.send(fa)
    ends, _ = corrupt_schedule(20, 32, flag=12)
    fb = Frame(0x200, b"")
    attach_babbler(bus, "B", fb.can_id, fb.data, start_ns=ends[31])
    env.run(until=ends[31] + 200_000 * BIT)
    # Sequence 1: error delimiter + IFS; sequences 2..128: the ends of B's first 127 frames.
    fb_bits = ref_len(fb)[1] + 3
    t_rec = ends[31] + 3 * BIT + 127 * fb_bits * BIT
    assert states[-1] == ("A", BUS_OFF, ERROR_ACTIVE, t_rec)
    data = [m for m in msgs if not m.is_error_frame]
    assert [m.arbitration_id for m in data[:129]] == [0x200] * 127 + [0x100, 0x200]
    assert rel(data[127]) == t_rec + ref_len(fa)[1] * BIT


def test_local_error_at_one_receiver() -> None:
    env, bus, msgs, _ = setup("A", "B", "C")
    a, b, c = bus.controllers
    rx: dict[str, list[int]] = {"B": [], "C": []}
    b.on_receive = lambda fr, t: rx["B"].append(t)
    c.on_receive = lambda fr, t: rx["C"].append(t)
    bus.add_hook(CorruptFrames(1, bit=30, detector="B", kind="stuff"))
    f = Frame(0x300, b"\x01\x02\x03\x04")
    a.send(f)
    e = (31 + 12 + 8) * BIT
    env.run(until=e + 1)
    # B: +1 for the error, +8 for the dominant bit after its flag; C +1; transmitter +8.
    assert (a.tec, b.rec, c.rec) == (8, 9, 1)
    (m,) = errors(msgs)
    assert rel(m) == e and m.data[2] & ~CAN_ERR_PROT_ACTIVE == 0x04  # stuff, not by the tx
    env.run()
    t_ok = e + 3 * BIT + ref_len(f)[1] * BIT
    assert rx == {"B": [t_ok], "C": [t_ok]}
    assert (a.tec, b.rec, c.rec) == (7, 8, 0)


def test_error_seen_by_all_nodes() -> None:
    env, bus, msgs, _ = setup("A", "B", "C")
    a, b, c = bus.controllers

    class Once:
        done = False

        def on_wire(self, tx: Any, frame: Frame, t_ns: int, eof_bits: int) -> BitError | None:
            if self.done:
                return None
            self.done = True
            assert eof_bits == ref_len(frame)[1]
            return BitError(eof_bits - 12, "all", "form")  # in the CRC sequence

    bus.add_hook(Once())
    f = Frame(0x300, b"\x05")
    a.send(f)
    env.run(until=1)
    _, eof = ref_len(f)
    e = (eof - 12 + 1 + 6 + 8) * BIT  # superposed flags: 6 bits
    env.run(until=e + 1)
    assert (a.tec, b.rec, c.rec) == (8, 1, 1)
    assert rel(errors(msgs)[0]) == e
    assert errors(msgs)[0].data[3] == CAN_ERR_PROT_LOC["CRC_SEQ"]


def test_passive_receiver_cannot_destroy_frame() -> None:
    env, bus, msgs, _ = setup("A", "B", "C")
    a, b, c = bus.controllers
    rx: dict[str, list[int]] = {"B": [], "C": []}
    b.on_receive = lambda fr, t: rx["B"].append(fr.can_id)
    c.on_receive = lambda fr, t: rx["C"].append(fr.can_id)
    b.rec = 130
    b.evaluate(0)
    assert b.state == ERROR_PASSIVE
    bus.add_hook(CorruptFrames(1, bit=30, detector="B"))
    a.send(Frame(0x10, b"\x01\x02\x03\x04"))
    a.send(Frame(0x11, b""))
    env.run(until=1)
    env.run()
    assert rx == {"B": [0x11], "C": [0x10, 0x11]}
    assert not errors(msgs, CAN_ERR_PROT)  # its flag is recessive: nothing on the wire
    # 130 -> 131 (error) -> 127 on the next good frame: error active again.
    assert b.rec == 127 and b.state == ERROR_ACTIVE
    # RX passive when forced, then passive -> RX warning (127 >= 96).
    assert [m.data[1] for m in errors(msgs, CAN_ERR_CRTL)] == [0x10, 0x04]


def test_passive_transmitter_suspends() -> None:
    env, bus, msgs, _ = setup("A", "B", "C")
    a, b, _c = bus.controllers
    a.tec = 130
    a.evaluate(0)
    fa, fb = Frame(0x100, b"\x01"), Frame(0x200, b"\x02")
    a.on_tx_done = lambda fr, t: a.send(fa) if a.tx_ok < 2 else None
    a.send(fa)
    b.send(fb)
    b.send(fb)
    env.run()
    ids = [m.arbitration_id for m in msgs if not m.is_error_frame]
    # A wins at t=0, then must suspend 8 bits: B's frame starts at the end of intermission.
    assert ids == [0x100, 0x200, 0x100, 0x200]
    la, lb = ref_len(fa)[1] + 3, ref_len(fb)[1] + 3
    data = [rel(m) for m in msgs if not m.is_error_frame]
    assert data[1] - data[0] == lb * BIT
    assert data[2] - data[1] == la * BIT
    assert a.tec == 128 and a.state == ERROR_PASSIVE


def test_passive_transmitter_alone_spacing() -> None:
    env, bus, msgs, _ = setup("A", "C")
    a = bus.controllers[0]
    a.tec = 200
    a.evaluate(0)
    f = Frame(0x100, b"\x01")
    for _ in range(3):
        a.send(f)
    env.run()
    t = [rel(m) for m in msgs if not m.is_error_frame]
    bits = ref_len(f)[1] + 3
    assert [t[1] - t[0], t[2] - t[1]] == [(bits + 8) * BIT] * 2
    assert a.tec == 197


def test_state_messages_back_to_active() -> None:
    env, bus, msgs, _ = setup("A", "B")
    a = bus.controllers[0]
    a.tec = 96
    a.evaluate(0)
    a.send(Frame(0x1, b""))
    env.run()
    crtl = errors(msgs, CAN_ERR_CRTL)
    assert [m.data[1] for m in crtl] == [CAN_ERR_CRTL_TX_WARNING, CAN_ERR_CRTL_ACTIVE]
    assert crtl[1].data[6] == 95
