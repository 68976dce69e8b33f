"""call_later, Timer and the hand-built frame messages behave exactly like the library's own."""

import simpy

from emulator.can.frame import Frame
from emulator.can.message import SimMessage, frame_message
from emulator.sched import call_later


def test_call_later_orders_like_timeouts():
    """Interleave bare events and Timeouts at equal and different instants: the callbacks
    run in the order SimPy gives the Timeouts (time, priority, insertion)."""
    env = simpy.Environment()
    order = []
    for i, delay in enumerate([5, 0, 5, 3, 0, 5]):
        if i % 2:
            call_later(env, delay, lambda ev, i=i: order.append((env.now, i)))
        else:
            env.timeout(delay).callbacks.append(lambda ev, i=i: order.append((env.now, i)))
    env.run()
    assert order == [(0, 1), (0, 4), (3, 3), (5, 0), (5, 2), (5, 5)]


def test_call_later_value_and_priority():
    env = simpy.Environment()
    seen = []
    call_later(env, 7, lambda ev: seen.append(("late", ev.value)), priority=2, value="x")
    env.timeout(7).callbacks.append(lambda ev: seen.append(("normal", ev.value)))
    env.run()
    assert seen == [("normal", None), ("late", "x")]


def test_frame_message_equals_a_constructed_message():
    for frame in (Frame(0x181, bytes(range(8))), Frame(0x1ABCDE, b"\x01", extended=True),
                  Frame(0x700, rtr=True, dlc=1), Frame(0x080, b"")):
        fast = frame_message(frame, 1_767_225_600_123_456_789, "can0")
        ref = SimMessage(timestamp=1_767_225_600_123_456_789 / 1e9,
                         arbitration_id=frame.can_id, is_extended_id=frame.extended,
                         is_remote_frame=frame.rtr, channel="can0", dlc=frame.dlc,
                         data=b"" if frame.rtr else frame.data, is_rx=True,
                         timestamp_ns=1_767_225_600_123_456_789)
        for slot in ("timestamp_ns", *ref.__slots__, *type(ref).__mro__[1].__slots__):
            if slot == "__weakref__":
                continue
            assert getattr(fast, slot) == getattr(ref, slot), slot



def _two_chains(use_timer: bool) -> list[tuple[int, str, int]]:
    """A self-re-arming callback (a Timer, or call_later each time) and a process of
    Timeouts, at the same delays with ties: the order in which their instants run."""
    from emulator.sched import Timer

    env = simpy.Environment()
    order: list[tuple[int, str, int]] = []
    delays = [3, 0, 2, 2, 0, 1]
    k = [0]

    def fire(_ev):
        order.append((env.now, "cb", k[0]))
        k[0] += 1
        if k[0] < len(delays):
            arm(delays[k[0]])

    if use_timer:
        arm = Timer(env, fire).arm
    else:
        def arm(d):
            call_later(env, d, fire)

    def chain():
        for j, d in enumerate(reversed(delays)):
            yield env.timeout(d)
            order.append((env.now, "timeout", j))

    env.process(chain())
    arm(delays[0])
    env.run()
    return order


def test_timer_orders_like_call_later():
    """A Timer re-armed from its own callback runs its instants where call_later (checked
    against Timeouts above) puts them, interleaved with Timeouts at equal times."""
    got, ref = _two_chains(True), _two_chains(False)
    assert got == ref
    assert len(got) == 12 and len({t for t, _, _ in got}) < 12  # ties happened


def test_timer_one_instant_pending():
    import pytest

    from emulator.sched import Timer

    env = simpy.Environment()
    seen = []
    timer = Timer(env, lambda ev: seen.append(env.now))
    timer.arm(5)
    with pytest.raises(RuntimeError, match="already pending"):
        timer.arm(1)
    env.run()
    timer.arm(2)  # processed: free again
    env.run()
    assert seen == [5, 7]
