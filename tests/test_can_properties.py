"""Property-based tests of the virtual CAN bus (hypothesis), through its public interface only:
`CanBus`, `attach`, `send`, `tec`/`rec`/`state`, listeners and hooks.

Random traffic from random nodes (random IDs, payloads, queueing instants, bit rates), with and
without injected bit errors and drops.  What must hold, checked against bit lengths computed
here from the ISO 11898-1 frame format (the string reference of test_can_bits):
no frame lost or duplicated (except an injected drop), per-sender order per ID, arbitration
won by the lowest pending identifier, one attempt on the wire at a time, each frame on the
wire for exactly its bit length, TEC/REC in range and consistent with the state, and every
bus-off followed by recovery once the fault clears.

Example counts come from the hypothesis profile (tests/conftest.py): `ci` by default, `long`
for a deeper search (`HYPOTHESIS_PROFILE=long python -m pytest tests/test_can_properties.py`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import simpy
from hypothesis import given
from hypothesis import strategies as st
from test_can_bits import ref_stuff, ref_unstuffed

from emulator.can import BUS_OFF, DROP, ERROR_ACTIVE, ERROR_PASSIVE, BitError, CanBus, Frame
from emulator.can.socketcan import CAN_ERR_ACK, CAN_ERR_PROT

BITRATES = (125_000, 250_000, 500_000, 1_000_000)


# -- independent references ---------------------------------------------------------------
def ref_bits(f: Frame) -> str:
    return ref_unstuffed(f.can_id, f.extended, f.rtr, f.dlc, f.data)


def ref_eof_len(f: Frame) -> int:
    """Bits from SOF to the end of EOF: stuffed SOF..CRC, CRC and ACK delimiters, ACK, 7 EOF."""
    return len(ref_stuff(ref_bits(f))) + 10


def ref_arbitration(f: Frame) -> str:
    """The arbitration field as sent, '0' dominant: ID (+ SRR, IDE, ID ext) and RTR, with the
    IDE bit that makes a base frame beat an extended one of the same base ID."""
    bits = ref_bits(f)
    return bits[1:33] if f.extended else bits[1:14]


# -- traffic ------------------------------------------------------------------------------
@dataclass(frozen=True)
class Item:
    node: int
    frame: Frame
    t_ns: int


@st.composite
def traffic(draw: Any) -> tuple[int, int, list[Item]]:
    """(bit rate, number of nodes, frames to queue).  Each identifier has one sender, as on
    any real network (two senders of one ID would collide in the data field)."""
    bitrate = draw(st.sampled_from(BITRATES))
    n = draw(st.integers(2, 4))
    items = []
    for _ in range(draw(st.integers(1, 40))):
        node = draw(st.integers(0, n - 1))
        ext = draw(st.booleans())
        top = (1 << 29 if ext else 1 << 11) - 1
        raw = draw(st.integers(0, top))
        can_id = raw - raw % n + node
        if can_id > top:
            can_id -= n
        rtr = draw(st.integers(0, 9)) == 0
        if rtr:
            frame = Frame(can_id, b"", extended=ext, rtr=True, dlc=draw(st.integers(0, 8)))
        else:
            frame = Frame(can_id, draw(st.binary(max_size=8)), extended=ext)
        t_ns = draw(st.integers(0, 3_000 * (1_000_000_000 // bitrate)))
        items.append(Item(node, frame, t_ns))
    return bitrate, n, items


@dataclass
class Faults:
    """Bit errors on attempts before `clear_ns` (one decision per attempt, cycled), drops of
    chosen queued frames."""

    clear_ns: int
    errors: list[tuple[bool, int, int]]  # (fail, bit position fraction in 1/64, detector)
    victim: int | None  # errors only on this node's attempts, if set
    drops: frozenset[int] = field(default_factory=frozenset)


@st.composite
def faults(draw: Any) -> Faults:
    errors = draw(st.lists(st.tuples(st.booleans(), st.integers(1, 63), st.integers(0, 5)),
                           min_size=1, max_size=64))
    if draw(st.booleans()):  # now and then a node that always fails: bus-off and recovery
        errors = [(True, b, 0) for _, b, _ in errors]
    return Faults(clear_ns=draw(st.integers(0, 20_000_000)), errors=errors,
                  victim=draw(st.none() | st.integers(0, 3)),
                  drops=frozenset(draw(st.lists(st.integers(0, 39), max_size=5))))


@dataclass
class Run:
    bit_ns: int
    names: list[str]
    queued: list[tuple[int, int, Frame]] = field(default_factory=list)  # (t, node, frame)
    dropped: list[Frame] = field(default_factory=list)
    attempts: list[tuple[int, str, Frame, bool]] = field(default_factory=list)  # t_sof, ...
    # (t_sof, receiver): attempts whose only detector was an error-passive receiver
    lost: set[tuple[int, str]] = field(default_factory=set)
    wire: list[tuple[int, Frame | None]] = field(default_factory=list)  # end, frame or error
    done: dict[str, list[tuple[int, Frame]]] = field(default_factory=dict)
    received: dict[str, list[tuple[int, Frame]]] = field(default_factory=dict)
    states: dict[str, list[tuple[int, str]]] = field(default_factory=dict)
    counters: list[tuple[str, int, int]] = field(default_factory=list)  # at every wire event
    settled: list[tuple[str, int, int, str]] = field(default_factory=list)  # after a change


def simulate(bitrate: int, n: int, items: list[Item], flt: Faults | None) -> Run:
    env = simpy.Environment()
    bus = CanBus(env, bitrate=bitrate)
    run = Run(bus.bit_ns, [f"N{i}" for i in range(n)])
    ctrls = []
    for name in run.names:
        run.done[name], run.received[name], run.states[name] = [], [], [(0, ERROR_ACTIVE)]
        ctrls.append(bus.attach(
            name, tx_queue_len=1000,
            on_receive=lambda f, t, name=name: run.received[name].append((t, f)),
            on_tx_done=lambda f, t, name=name: run.done[name].append((t, f)),
            on_state_change=lambda o, s, t, name=name: changed(name, s, t)))

    def changed(name: str, state: str, t: int) -> None:
        run.states[name].append((t, state))
        c = ctrls[run.names.index(name)]
        run.settled.append((name, c.tec, c.rec, state))

    def sample_counters() -> None:
        for c in ctrls:
            run.counters.append((c.name, c.tec, c.rec))

    def listener(msg: Any) -> None:
        t = msg.timestamp_ns - bus.epoch_ns
        if not msg.is_error_frame:
            run.wire.append((t, Frame(msg.arbitration_id, bytes(msg.data), msg.is_extended_id,
                                      msg.is_remote_frame, msg.dlc)))
        elif msg.arbitration_id & (CAN_ERR_PROT | CAN_ERR_ACK):
            run.wire.append((t, None))  # an error frame ended (end of its delimiter)
        sample_counters()

    bus.add_listener(listener)

    class Recorder:
        """Every attempt at SOF; injects the drawn bit errors before `clear_ns`."""

        def on_wire(self, tx: Any, frame: Frame, t_ns: int, eof_bits: int) -> BitError | None:
            k = len(run.attempts)
            fail = False
            err = None
            if flt is not None and t_ns < flt.clear_ns and (
                    flt.victim is None or tx.name == f"N{flt.victim % n}"):
                fail, where, det = flt.errors[k % len(flt.errors)]
                if fail:
                    n_crc = len(ref_stuff(ref_bits(frame)))  # SOF..CRC, stuffed
                    others = [x for x in run.names if x != tx.name]
                    detector = "tx" if det < 2 else "all" if det < 4 else others[det % len(others)]
                    err = BitError(max(1, where * n_crc // 64), detector=detector)
                    if detector in run.names and \
                            ctrls[run.names.index(detector)].state == ERROR_PASSIVE:
                        # ISO 11898-1: a passive receiver's error flag is recessive, so the
                        # frame completes for everyone else and only that receiver drops it.
                        fail = False
                        run.lost.add((t_ns, detector))
            run.attempts.append((t_ns, tx.name, frame, fail))
            return err

        def on_queue(self, ctrl: Any, frame: Frame, t_ns: int) -> Any:
            if flt is not None and len(run.queued) in flt.drops:
                run.dropped.append(frame)
                return DROP
            return None

    bus.add_hook(Recorder())

    def sender(item: Item) -> Any:
        yield env.timeout(item.t_ns)
        index = len(run.queued)
        if ctrls[item.node].send(item.frame):
            if not (flt is not None and index in flt.drops):
                run.queued.append((env.now, item.node, item.frame))
            else:
                run.queued.append((env.now, -1, item.frame))

    for item in items:
        env.process(sender(item))
    env.run()
    run.settled.extend((c.name, c.tec, c.rec, c.state) for c in ctrls)
    return run


def state_at(run: Run, name: str, t: int) -> str:
    state = ERROR_ACTIVE
    for ts, s in run.states[name]:
        if ts <= t:
            state = s
    return state


# -- the properties -----------------------------------------------------------------------
def check_delivery(run: Run) -> None:
    """Every accepted, undropped frame is sent exactly once; each sender's frames of one ID
    leave in the order they were queued; each receiver gets every frame of the others once
    (except while it is bus-off, or when its own error flag was passive)."""
    wire = [(t, f) for t, f in run.wire if f is not None]
    for i, name in enumerate(run.names):
        mine = [f for _, node, f in run.queued if node == i]
        sent = [f for _, f in run.done[name]]
        assert sorted(map(repr, sent)) == sorted(map(repr, mine)), f"{name}: lost or duplicated"
        # Per identifier (a remote request and a data frame of one ID are different
        # arbitration fields: the data frame wins, whenever it was queued).
        for arb in {ref_arbitration(f) for f in mine}:
            assert [f for f in sent if ref_arbitration(f) == arb] == \
                [f for f in mine if ref_arbitration(f) == arb], f"{name}: order of {arb}"
    senders = {}
    for name in run.names:
        for t, _f in run.done[name]:
            senders[t] = name
    assert len(senders) == len(wire) == sum(len(d) for d in run.done.values())
    sof = {t_end: a[0] for a, (t_end, f) in zip(run.attempts, run.wire, strict=True) if f}
    for name in run.names:
        expected = [(t, f) for t, f in wire
                    if senders[t] != name and state_at(run, name, t) != BUS_OFF
                    and (sof[t], name) not in run.lost]
        assert run.received[name] == expected, f"{name}: receptions"


def check_wire(run: Run) -> None:
    """One attempt at a time: each starts at least 3 bits (intermission) after the previous
    one ended; a successful frame occupies the bus for exactly its bit length."""
    assert len(run.attempts) == len(run.wire)
    prev_end = None
    for (t_sof, _name, frame, _fail), (t_end, got) in zip(run.attempts, run.wire, strict=True):
        if prev_end is not None:
            assert t_sof >= prev_end + 3 * run.bit_ns, "two frames on the wire"
        if got is not None:
            assert got == frame
            assert t_end - t_sof == ref_eof_len(frame) * run.bit_ns
        else:
            assert t_end - t_sof >= (1 + 6 + 8) * run.bit_ns  # a bit, a flag, a delimiter
        prev_end = t_end


def check_arbitration(run: Run) -> None:
    """At each SOF the winner has the lowest arbitration field of all frames pending at
    nodes that compete (error active now and a few bits before: a passive transmitter
    suspends after its own transmission, a bus-off one is silent)."""
    done_at: dict[tuple[str, int], int] = {}
    pending: list[tuple[int, str, Frame, int]] = []
    for name in run.names:
        seen: dict[str, int] = {}
        for t, f in run.done[name]:
            key = repr(f)
            seen[key] = seen.get(key, 0) + 1
            done_at[(name + key, seen[key])] = t
    count: dict[str, int] = {}
    for t_q, node, f in run.queued:
        if node < 0:
            continue
        name = run.names[node]
        key = name + repr(f)
        count[key] = count.get(key, 0) + 1
        pending.append((t_q, name, f, done_at[(key, count[key])]))
    for t_sof, name, frame, _fail in run.attempts:
        quiet = 12 * run.bit_ns
        if any(state_at(run, n, t) != ERROR_ACTIVE for n in run.names
               for t in (t_sof, t_sof - quiet)):
            continue
        win = ref_arbitration(frame)
        for t_q, other, f, t_done in pending:
            if t_q <= t_sof < t_done:
                assert win <= ref_arbitration(f), (
                    f"{name} won with {frame} at {t_sof} over pending {f} of {other}")


def check_confinement(run: Run) -> None:
    """TEC and REC stay in range and agree with the state; every bus-off ends in recovery."""
    for name, tec, rec in run.counters:
        # TEC reaches at most 255 + 8 (the error that sends a node bus-off); REC is never
        # negative (ISO 11898-1 bounds it only through the passive-to-127 rule).
        assert 0 <= tec <= 255 + 8 and rec >= 0, (name, tec, rec)
    for name, tec, rec, state in run.settled:
        if state == BUS_OFF:
            assert tec > 255, (name, tec)
        else:
            assert tec <= 255, (name, tec)
            assert (state == ERROR_PASSIVE) == (tec >= 128 or rec >= 128), (name, tec, rec, state)
    for name in run.names:
        states = [s for _, s in run.states[name]]
        for i, s in enumerate(states):
            if s == BUS_OFF:
                assert ERROR_ACTIVE in states[i + 1:], f"{name} never recovered"
        assert states[-1] != BUS_OFF


@given(traffic())
def test_fault_free_traffic(case: tuple[int, int, list[Item]]) -> None:
    """Without faults: all properties, and no error frame at all."""
    run = simulate(*case, None)
    assert all(f is not None for _, f in run.wire)
    check_delivery(run)
    check_wire(run)
    check_arbitration(run)
    check_confinement(run)


@given(traffic(), faults())
def test_traffic_with_bit_errors_and_drops(case: tuple[int, int, list[Item]],
                                           flt: Faults) -> None:
    """With bit errors until the fault clears and some dropped frames: nothing else is lost,
    every failed attempt is retried, every bus-off recovers."""
    run = simulate(*case, flt)
    assert len(run.dropped) == sum(1 for _, node, _ in run.queued if node < 0)
    check_delivery(run)
    check_wire(run)
    check_arbitration(run)
    check_confinement(run)
    failed = sum(1 for *_, fail in run.attempts if fail)
    assert sum(1 for _, f in run.wire if f is None) == failed


def test_passive_receiver_loses_only_its_own_copy() -> None:
    """The case hypothesis found: at 1 Mbit/s a receiver that alone detects an error on
    every attempt becomes error passive after 15 error frames (REC 128 and more); on the 16th
    attempt its flag is recessive, so the frame completes for the sender and is lost by that
    receiver only (ISO 11898-1's passive error flag)."""
    frame = Frame(0, b"", rtr=True, dlc=0)
    run = simulate(1_000_000, 2, [Item(0, frame, 0)],
                   Faults(clear_ns=375_001, errors=[(True, 1, 4)], victim=None))
    assert [s for _, s in run.states["N1"]] == [ERROR_ACTIVE, ERROR_PASSIVE]
    assert [f for _, f in run.wire if f is not None] == [frame]
    assert run.received["N1"] == [] and len(run.lost) == 1
    check_delivery(run)
    check_wire(run)
