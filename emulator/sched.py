"""Calling back at a later simulated instant with one bare SimPy event.

The boards' timers, the A/D conversions and the bus's frame ends are the most frequent events
of the emulator.  `call_later` schedules a pre-triggered `simpy.Event` exactly where a
`Timeout` of the same delay would go (same instant, priority and insertion order), without
`Timeout.__init__`'s checks: the attributes it sets are the ones SimPy 4 gives a triggered
event (`env`, `callbacks`, `_ok`, `_value`).  pyproject pins `simpy<5` for this reason, and
tests/test_sched.py checks the ordering against real Timeouts.

`Timer` is the same for a callback that re-arms itself instant after instant (a board's
timer interrupt): one event, scheduled again each time once SimPy has processed it, instead
of a new one per instant.

`SimClock` is how the emulator reads SimPy's clock: integer nanoseconds, from `_now`.

`Queue` is `Environment.schedule` for the callers that schedule on every instant (the bus,
`Timer`).
"""

from __future__ import annotations

from collections.abc import Callable
from heapq import heappush
from typing import Any, Protocol, cast

import simpy
from simpy.core import NORMAL
from simpy.events import Event, EventPriority

_new = object.__new__


class SimClock(Protocol):
    """SimPy's clock as the emulator uses it: SimPy types `now` int | float, the emulator
    schedules integer nanoseconds only.  `_now`, not the property, which costs a call on the
    hottest paths.  Use: `cast(SimClock, env)._now`, the cast done once."""

    _now: int


HeapEntry = tuple[int | float, EventPriority, int, Event]
"""One entry of SimPy 4's event queue: (time, priority, event id, event)."""


def _bare_event(env: simpy.Environment, fn: Callable[[Event], None], value: Any) -> Event:
    """A triggered event that runs `fn` (what `Timeout.__init__` leaves, without its checks)."""
    ev = _new(Event)
    ev.env = env
    ev.callbacks = [fn]
    ev._ok = True
    ev._value = value
    return ev


def call_later(env: simpy.Environment, delay_ns: int, fn: Callable[[Event], None],
               priority: int = NORMAL, value: Any = None) -> None:
    """Run `fn(event)` `delay_ns` from now (integer nanoseconds, >= 0)."""
    env.schedule(_bare_event(env, fn, value), EventPriority(priority), delay_ns)


class Queue:
    """SimPy's event queue for a caller that schedules often (the bus, a board's timer).

    `schedule` is SimPy 4's `Environment.schedule` (one heap entry (time, priority, event id,
    event), the id from the environment's own counter), with the queue, the counter's
    `__next__` and the clock read once, at construction (SimPy never replaces them): no call
    into the interpreted method and no lookup of `next` per event.
    """

    __slots__ = ("env", "_queue", "_next_id", "_sim")

    def __init__(self, env: simpy.Environment) -> None:
        self.env = env
        self._queue: list[HeapEntry] = env._queue
        self._next_id: Callable[[], int] = env._eid.__next__
        self._sim = cast(SimClock, env)

    def schedule(self, ev: Event, delay_ns: int, priority: int = NORMAL) -> None:
        """Schedule the triggered event `ev` `delay_ns` from now."""
        heappush(self._queue, (self._sim._now + delay_ns, EventPriority(priority),
                               self._next_id(), ev))

    def call_later(self, delay_ns: int, fn: Callable[[Event], None], priority: int = NORMAL,
                   value: Any = None) -> None:
        """`call_later(env, delay_ns, fn, priority, value)`."""
        self.schedule(_bare_event(self.env, fn, value), delay_ns, priority)


class Timer:
    """`call_later(env, delay_ns, fn, priority, value)` again and again on one reused event: at
    most one instant pending (`arm` while one is pending raises; `pending` says), each where
    `call_later` would put it (same instant, priority and insertion order).  SimPy sets a
    processed event's callbacks to None; arming puts `fn` back and schedules the event again."""

    __slots__ = ("_ev", "_callbacks", "_queue", "_priority")

    def __init__(self, env: simpy.Environment, fn: Callable[[Event], None],
                 priority: int = NORMAL) -> None:
        # Any: SimPy types `callbacks` as a list, but a processed event's is None (and a
        # compiled caller would check the declared type on every read).
        ev: Any = _new(Event)
        ev.env = env
        ev.callbacks = None  # processed: nothing pending
        ev._ok = True
        ev._value = None
        self._ev = ev
        self._callbacks = [fn]  # SimPy only iterates it: the one list serves every instant
        self._queue = Queue(env)
        self._priority = priority

    @property
    def pending(self) -> bool:
        """An instant is scheduled and has not run yet."""
        return self._ev.callbacks is not None

    def arm(self, delay_ns: int, value: Any = None) -> None:
        """Run fn `delay_ns` from now (integer nanoseconds, >= 0) with `value` as the event's."""
        ev = self._ev
        if ev.callbacks is not None:
            raise RuntimeError("Timer.arm: an instant is already pending")
        ev.callbacks = self._callbacks
        ev._value = value
        self._queue.schedule(ev, delay_ns, self._priority)
