"""Fault-confinement details checked against ISO 11898-1 rules and linux/can/error.h values
written out here: the echo flag needs another error-active node, suspend transmission is
decided after the TEC decrement, SocketCAN error locations, single-shot transmission."""

from __future__ import annotations

from test_can_errors import BIT, errors, ref_len, rel, setup

from emulator.can import ERROR_ACTIVE, ERROR_PASSIVE, CorruptFrames, Frame

# linux/can/error.h
LOC_SRTR = 0x04
LOC_RTR = 0x0C
ERR_PROT = 0x08
ERR_ACK = 0x20
PROT_TX = 0x80


def _make_passive(c, tec: int = 0, rec: int = 0) -> None:
    c.tec, c.rec = tec, rec
    c.evaluate(0)


def test_local_error_with_only_passive_others_has_no_echo() -> None:
    env, bus, msgs, _ = setup("A", "B", "C")
    a, b, c = bus.controllers
    _make_passive(a, tec=130)
    _make_passive(c, rec=130)
    assert (a.state, b.state, c.state) == (ERROR_PASSIVE, ERROR_ACTIVE, ERROR_PASSIVE)
    bus.add_hook(CorruptFrames(1, bit=30, detector="B", kind="stuff"))
    a.send(Frame(0x300, b"\x01\x02\x03\x04"))
    env.run(until=1)
    # B's active flag is answered only by passive (recessive) flags: 6 dominant bits, and B
    # sees recessive after its flag: REC +1, not +9.
    e = (31 + 6 + 8) * BIT
    env.run(until=e + 1)
    (m,) = errors(msgs, ERR_PROT)
    assert rel(m) == e
    assert b.rec == 1 and c.rec == 131 and a.tec == 138


def test_local_error_with_an_active_other_echoes() -> None:
    env, bus, msgs, _ = setup("A", "B", "C")
    a, b, c = bus.controllers
    _make_passive(a, tec=130)
    bus.add_hook(CorruptFrames(1, bit=30, detector="B", kind="stuff"))
    a.send(Frame(0x300, b"\x01\x02\x03\x04"))
    e = (31 + 12 + 8) * BIT  # C is error-active: it answers dominant
    env.run(until=e + 1)
    assert rel(errors(msgs, ERR_PROT)[0]) == e
    assert (b.rec, c.rec) == (9, 1)


def test_suspend_decided_after_the_tec_decrement() -> None:
    env, bus, msgs, _ = setup("A", "B", "C")
    a, b, _c = bus.controllers
    _make_passive(a, tec=128)
    fa, fb = Frame(0x100, b"\x01"), Frame(0x200, b"\x02")
    a.on_tx_done = lambda fr, t: a.send(fa) if a.tx_ok < 2 else None
    a.send(fa)
    b.send(fb)
    env.run()
    # The first good frame takes TEC 128 -> 127: A is error-active when the frame ends and
    # does not suspend, so its second frame wins the arbitration right after intermission.
    ids = [m.arbitration_id for m in msgs if not m.is_error_frame]
    assert ids == [0x100, 0x100, 0x200]
    t = [rel(m) for m in msgs if not m.is_error_frame]
    assert t[1] - t[0] == (ref_len(fa)[1] + 3) * BIT
    assert a.tec == 126 and a.state == ERROR_ACTIVE


def _error_location(frame: Frame, bit: int) -> int:
    env, bus, msgs, _ = setup("A", "B")
    bus.add_hook(CorruptFrames(1, bit=bit, detector="tx"))
    bus.controllers[0].send(frame)
    env.run(until=500 * BIT)
    (m,) = errors(msgs, ERR_PROT)
    return m.data[3]


def test_rtr_bit_locations() -> None:
    # Base frame, id 01010101010: no stuff bits before RTR, which is wire bit 12.
    assert _error_location(Frame(0x2AA, b"\x00"), 12) == LOC_SRTR
    # Extended frame: SOF, 11 alternating base bits, SRR=1 IDE=1, 18 alternating bits (from
    # 0): still no run of five, so SRR is bit 12 and RTR bit 32.
    ext = (0x2AA << 18) | int("01" * 9, 2)
    assert _error_location(Frame(ext, b"\x00", extended=True), 12) == LOC_SRTR
    assert _error_location(Frame(ext, b"\x00", extended=True), 32) == LOC_RTR


def test_ack_error_has_the_prot_class_bit() -> None:
    env, bus, msgs, _ = setup("A")
    bus.controllers[0].send(Frame(0x123, b""))
    env.run(until=200 * BIT)
    m = errors(msgs)[0]
    assert m.arbitration_id & (ERR_ACK | ERR_PROT) == ERR_ACK | ERR_PROT
    assert m.data[2] & PROT_TX


def test_one_shot_no_retransmission_after_error() -> None:
    env, bus, msgs, _ = setup()
    a = bus.attach("A", one_shot=True)
    f = Frame(0x123, b"\x01")
    a.send(f)
    env.run(until=2000 * BIT)
    assert len(errors(msgs)) == 1  # alone: one ACK error, then nothing
    assert a.pending == 0 and a.tx_aborted == 1 and a.tec == 8


def test_one_shot_loser_drops_its_frame() -> None:
    env, bus, msgs, _ = setup("B")
    a = bus.attach("A", one_shot=True)
    b = bus.controllers[0]
    a.send(Frame(0x200, b"\x01"))
    b.send(Frame(0x100, b"\x02"))
    env.run()
    assert [m.arbitration_id for m in msgs if not m.is_error_frame] == [0x100]
    assert a.arb_lost == 1 and a.pending == 0
