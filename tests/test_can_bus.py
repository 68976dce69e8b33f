"""Bus timing, arbitration, listeners and hooks of the virtual CAN bus."""

from __future__ import annotations

from collections.abc import Generator
from typing import Any

import can
import numpy as np
import pytest
import simpy

from emulator.can import (
    DEFAULT_EPOCH_NS,
    DROP,
    CanBus,
    Delay,
    Frame,
    SimMessage,
    attach_babbler,
    eof_bits,
    frame_bits,
)


def make_bus(bitrate: int = 1_000_000, **kw: Any) -> tuple[simpy.Environment, CanBus,
                                                            list[SimMessage]]:
    env = simpy.Environment()
    bus = CanBus(env, bitrate=bitrate, **kw)
    msgs: list[SimMessage] = []
    bus.add_listener(msgs.append)
    return env, bus, msgs


@pytest.mark.parametrize("bitrate,bit_ns", [(125_000, 8000), (250_000, 4000), (500_000, 2000),
                                            (800_000, 1250), (1_000_000, 1000)])
def test_bitrates_accepted(bitrate: int, bit_ns: int) -> None:
    assert CanBus(simpy.Environment(), bitrate=bitrate).bit_ns == bit_ns


@pytest.mark.parametrize("bitrate", [300_000, 3_000_000, 0, -1, 1e6])
def test_bitrates_rejected(bitrate: Any) -> None:
    with pytest.raises(ValueError):
        CanBus(simpy.Environment(), bitrate=bitrate)


def test_single_frame_timing_and_message() -> None:
    env, bus, msgs = make_bus()
    got: list[tuple[Frame, int]] = []
    a = bus.attach("A", on_receive=lambda f, t: got.append((f, t)))
    done: list[int] = []
    a.on_tx_done = lambda f, t: done.append(t)
    bus.attach("B", on_receive=lambda f, t: got.append((f, t)))
    f = Frame(0x181, b"\x01\x02\x03")

    def proc() -> Generator[simpy.Event, None, None]:
        yield env.timeout(5000)
        assert a.send(f)

    env.process(proc())
    env.run()
    t_eof = 5000 + eof_bits(f) * 1000
    assert got == [(f, t_eof)]  # the transmitter does not receive its own frame
    assert done == [t_eof]
    (m,) = msgs
    assert isinstance(m, can.Message)
    assert m.timestamp_ns == DEFAULT_EPOCH_NS + t_eof
    assert m.timestamp == (DEFAULT_EPOCH_NS + t_eof) / 1e9
    assert (m.arbitration_id, m.dlc, bytes(m.data)) == (0x181, 3, b"\x01\x02\x03")
    assert m.channel == "can0" and m.is_rx and not m.is_extended_id and not m.is_error_frame
    assert not m.is_remote_frame
    assert bus.idle


def test_remote_and_extended_messages() -> None:
    env, bus, msgs = make_bus(name="vcan3")
    a = bus.attach("A")
    bus.attach("B")
    a.send(Frame(0x1ABCDE, b"\xaa", extended=True))
    a.send(Frame(0x7F0, rtr=True, dlc=4))
    env.run()
    # The extended id's base part (0x1ABCDE >> 18 = 6) beats 0x7F0.
    assert [(m.arbitration_id, m.is_extended_id, m.is_remote_frame, m.dlc) for m in msgs] == [
        (0x1ABCDE, True, False, 1), (0x7F0, False, True, 4)]
    assert all(m.channel == "vcan3" for m in msgs)


def test_arbitration_same_instant_many_processes() -> None:
    """Frames queued at one instant by several processes and controllers all arbitrate."""
    env, bus, msgs = make_bus()
    ctrls = [bus.attach(n) for n in ("A", "B", "C", "D")]
    order = [
        (0, Frame(0x300, b"\x01")),
        (1, Frame(0x100, rtr=True, dlc=1)),  # same id as a data frame: the data frame wins
        (2, Frame(0x100, b"\x02")),
        (3, Frame(0x100 << 18, b"", extended=True)),  # same base id, extended: loses to both
        (0, Frame((0x0FF << 18) | 0x3FFFF, b"", extended=True)),  # base 0x0FF beats 0x100
        (1, Frame(0x101, b"")),
    ]

    def sender(i: int, f: Frame, hops: int) -> Generator[simpy.Event, None, None]:
        yield env.timeout(10_000)
        for _ in range(hops):  # zero-delay hops: still the same instant
            yield env.timeout(0)
        ctrls[i].send(f)

    for hop, (i, f) in enumerate(order):
        env.process(sender(i, f, hop % 3))
    env.run()
    ids = [(m.arbitration_id, m.is_extended_id, m.is_remote_frame) for m in msgs]
    assert ids == [((0x0FF << 18) | 0x3FFFF, True, False), (0x100, False, False),
                   (0x100, False, True), (0x100 << 18, True, False), (0x101, False, False),
                   (0x300, False, False)]
    # Strictly back to back from t=10 us: no idle gap anywhere.
    t = 10_000
    for m, f in zip(msgs, sorted((f for _, f in order), key=lambda f: ids.index(
            (f.can_id, f.extended, f.rtr))), strict=True):
        t += eof_bits(f) * 1000
        assert m.timestamp_ns - DEFAULT_EPOCH_NS == t
        t += 3000


def test_loser_waits_and_late_frame_does_not_join() -> None:
    env, bus, msgs = make_bus()
    a, b = bus.attach("A"), bus.attach("B")
    fa, fb = Frame(0x200, b"\x00"), Frame(0x100, b"\x00")

    def late() -> Generator[simpy.Event, None, None]:
        yield env.timeout(1)  # 1 ns after A started: A is already on the wire
        b.send(fb)

    a.send(fa)
    env.process(late())
    env.run()
    assert [m.arbitration_id for m in msgs] == [0x200, 0x100]
    assert msgs[1].timestamp_ns - msgs[0].timestamp_ns == frame_bits(fb) * 1000


def test_frame_queued_during_intermission_arbitrates_at_idle() -> None:
    env, bus, msgs = make_bus()
    a, b = bus.attach("A"), bus.attach("B")
    f1, f2, f3 = Frame(0x300, b"\x01"), Frame(0x200, b"\x02"), Frame(0x100, b"\x03")
    a.send(f1)
    t_eof = eof_bits(f1) * 1000

    def in_ifs() -> Generator[simpy.Event, None, None]:
        yield env.timeout(1)
        a.send(f2)  # a higher-priority frame queued behind the one on the wire
        yield env.timeout(t_eof + 2000 - 1)  # 2 bits into intermission
        b.send(f3)

    env.process(in_ifs())
    env.run()
    # f1 was already on the wire; then f3 (queued during IFS) beats a's f2.
    assert [m.arbitration_id for m in msgs] == [0x300, 0x100, 0x200]


def test_receive_callback_reply_same_instant() -> None:
    """A node answering in its receive handler joins the arbitration at the next idle."""
    env, bus, msgs = make_bus()
    a = bus.attach("A")
    bus.attach("B", on_receive=lambda f, t: b.send(Frame(0x050, b"")))
    b = bus.controllers[1]
    a.send(Frame(0x080, b""))
    a.send(Frame(0x060, b"\x01"))
    env.run(until=400_000)
    assert [m.arbitration_id for m in msgs[:3]] == [0x060, 0x050, 0x080]


def test_tx_queue_priority_fifo_and_capacity() -> None:
    env, bus, msgs = make_bus()
    a = bus.attach("A", tx_queue_len=4)
    bus.attach("B")
    assert a.send(Frame(0x300, b"\x01"))
    assert a.send(Frame(0x100, b"\x01"))
    assert a.send(Frame(0x100, b"\x02"))
    assert a.send(Frame(0x200, b""))
    assert not a.send(Frame(0x001, b""))  # full
    assert a.pending == 4
    env.run()
    assert [(m.arbitration_id, bytes(m.data)) for m in msgs] == [
        (0x100, b"\x01"), (0x100, b"\x02"), (0x200, b""), (0x300, b"\x01")]


@pytest.mark.parametrize("bitrate", [1_000_000, 125_000, 800_000])
def test_saturated_bus_back_to_back(bitrate: int) -> None:
    env, bus, msgs = make_bus(bitrate)
    bit_ns = 1_000_000_000 // bitrate
    rng = np.random.default_rng(bitrate)
    ctrls = [bus.attach(f"N{i}", tx_queue_len=10_000) for i in range(3)]
    sent = []
    for i in range(300):
        ext = bool(rng.integers(2))
        f = Frame(int(rng.integers(0, 1 << (29 if ext else 11))),
                  rng.bytes(int(rng.integers(0, 9))), extended=ext)
        sent.append(f)
        assert ctrls[i % 3].send(f)
    env.run()
    assert len(msgs) == 300
    frames = [Frame(m.arbitration_id, bytes(m.data), extended=m.is_extended_id) for m in msgs]
    assert sorted(frames, key=repr) == sorted(sent, key=repr)
    t0 = msgs[0].timestamp_ns - DEFAULT_EPOCH_NS
    assert t0 == eof_bits(frames[0]) * bit_ns
    for prev, m, f in zip(msgs, msgs[1:], frames[1:], strict=False):
        assert m.timestamp_ns - prev.timestamp_ns == frame_bits(f) * bit_ns
    # Bus busy bits = sum of frame lengths incl. intermission.
    assert bus.busy_bits == sum(frame_bits(f) for f in frames)
    assert env.now == t0 + sum(frame_bits(f) for f in frames[1:]) * bit_ns + 3 * bit_ns


def test_events_per_frame_constant() -> None:
    env = simpy.Environment()
    bus = CanBus(env)
    ctrls = [bus.attach(f"N{i}", tx_queue_len=1000) for i in range(4)]
    for i in range(400):
        ctrls[i % 4].send(Frame(0x100 + i, b"\x00" * (i % 9)))
    steps = 0
    while env.peek() != float("inf"):
        env.step()
        steps += 1
    assert bus.frames_ok == 400
    assert steps <= 2 * 400 + 2


def test_queue_hooks_drop_delay_replace() -> None:
    env, bus, msgs = make_bus()
    a = bus.attach("A")
    bus.attach("B")

    class Hook:
        def on_queue(self, ctrl: Any, frame: Frame, t_ns: int) -> Any:
            if frame.can_id == 0x1:
                return DROP
            if frame.can_id == 0x2:
                return Delay(50_000)
            if frame.can_id == 0x3:
                return Frame(0x3, b"\xee")
            return None

    bus.add_hook(Hook())
    for i in (1, 2, 3, 4):
        assert a.send(Frame(i, b"\x00"))
    env.run()
    # Frame 3 is on the wire (55 bits) when the delayed frame 2 arrives at 50 us; it beats 4.
    f3 = Frame(3, b"\xee")
    assert [(m.arbitration_id, bytes(m.data)) for m in msgs] == [
        (3, b"\xee"), (2, b"\x00"), (4, b"\x00")]
    assert msgs[1].timestamp_ns - msgs[0].timestamp_ns == frame_bits(Frame(2, b"\0")) * 1000
    assert msgs[0].timestamp_ns - DEFAULT_EPOCH_NS == eof_bits(f3) * 1000 > 50_000


def test_receive_hook_drops_per_controller() -> None:
    env, bus, msgs = make_bus()
    got: dict[str, list[int]] = {"B": [], "C": []}
    a = bus.attach("A")
    bus.attach("B", on_receive=lambda f, t: got["B"].append(f.can_id))
    bus.attach("C", on_receive=lambda f, t: got["C"].append(f.can_id))

    class RxDrop:
        def on_receive(self, rx: Any, frame: Frame, t_ns: int) -> bool:
            return not (rx.name == "B" and frame.can_id == 0x10)

    bus.add_hook(RxDrop())
    a.send(Frame(0x10, b""))
    a.send(Frame(0x11, b""))
    env.run()
    assert got == {"B": [0x11], "C": [0x10, 0x11]}
    assert len(msgs) == 2  # the wire carried both
    with pytest.raises(TypeError):
        bus.add_hook(object())


def test_babbler_starves_higher_ids() -> None:
    env, bus, msgs = make_bus()
    a = bus.attach("A")
    bus.attach("B")
    attach_babbler(bus, "BAB", 0x000, b"\xff" * 8, start_ns=100_000, stop_ns=2_000_000)

    def periodic() -> Generator[simpy.Event, None, None]:
        while True:
            a.send(Frame(0x181, b"\x01"))
            yield env.timeout(200_000)

    env.process(periodic())
    env.run(until=3_000_000)
    during = [m for m in msgs if 300_000 < m.timestamp_ns - DEFAULT_EPOCH_NS < 2_000_000]
    assert during and all(m.arbitration_id == 0 for m in during)
    after = [m.arbitration_id for m in msgs if m.timestamp_ns - DEFAULT_EPOCH_NS > 2_200_000]
    assert 0x181 in after and 0 not in after


@pytest.mark.parametrize("ext", [".log", ".asc", ".blf", ".csv"])
def test_messages_go_through_python_can_writers(tmp_path: Any, ext: str) -> None:
    env, bus, msgs = make_bus()
    a = bus.attach("A")
    bus.attach("B")
    path = tmp_path / f"t{ext}"
    writer = can.Logger(str(path))
    bus.add_listener(writer)
    a.send(Frame(0x181, b"\x01\x02"))
    a.send(Frame(0x1234567, b"\xff", extended=True))
    env.run()
    writer.stop()
    back = [m for m in can.LogReader(str(path)) if not m.is_error_frame]
    assert [(m.arbitration_id, bytes(m.data)) for m in back] == [
        (m.arbitration_id, bytes(m.data)) for m in msgs]
    # .asc stores times relative to its start; compare the spacing there, absolute elsewhere.
    assert abs((back[1].timestamp - back[0].timestamp)
               - (msgs[1].timestamp_ns - msgs[0].timestamp_ns) / 1e9) < 1e-6
    if ext != ".asc":
        for m, orig in zip(back, msgs, strict=True):
            assert abs(m.timestamp - orig.timestamp) < 1e-6
