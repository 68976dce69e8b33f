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
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol

import simpy
from simpy.core import NORMAL
from simpy.events import Event, EventPriority

_new = object.__new__


class SimClock(Protocol):
    """SimPy's clock as the emulator uses it: SimPy types `now` int | float, the emulator
    schedules integer nanoseconds only.  `_now`, not the property, which costs a call on the
    hottest paths.  Use: `cast(SimClock, env)._now`, the cast done once."""

    _now: int


def call_later(env: simpy.Environment, delay_ns: int, fn: Callable[[Event], None],
               priority: int = NORMAL, value: Any = None) -> None:
    """Run `fn(event)` `delay_ns` from now (integer nanoseconds, >= 0)."""
    ev = _new(Event)
    ev.env = env
    ev.callbacks = [fn]
    ev._ok = True
    ev._value = value
    env.schedule(ev, EventPriority(priority), delay_ns)  # NewType: the int itself


class Timer:
    """`call_later(env, delay_ns, fn)` again and again on one reused event: at most one
    instant pending (`arm` while one is pending raises), each where `call_later` would put
    it (same instant, priority and insertion order).  SimPy sets a processed event's
    callbacks to None; arming puts `fn` back and schedules the event again."""

    __slots__ = ("_ev", "_callbacks", "_schedule")

    def __init__(self, env: simpy.Environment, fn: Callable[[Event], None]) -> None:
        # Any: SimPy types `callbacks` as a list, but a processed event's is None (and a
        # compiled caller would check the declared type on every read).
        ev: Any = _new(Event)
        ev.env = env
        ev.callbacks = None  # processed: nothing pending
        ev._ok = True
        ev._value = None
        self._ev = ev
        self._callbacks = [fn]  # SimPy only iterates it: the one list serves every instant
        self._schedule = env.schedule

    def arm(self, delay_ns: int) -> None:
        """Run fn `delay_ns` from now (integer nanoseconds, >= 0)."""
        ev = self._ev
        if ev.callbacks is not None:
            raise RuntimeError("Timer.arm: an instant is already pending")
        ev.callbacks = self._callbacks
        self._schedule(ev, NORMAL, delay_ns)
