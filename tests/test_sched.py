"""call_later and the hand-built frame messages behave exactly like the library's own."""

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
