"""Calling back at a later simulated instant with one bare SimPy event.

The boards' timers, the A/D conversions and the bus's frame ends are the most frequent events
of the emulator.  `call_later` schedules a pre-triggered `simpy.Event` exactly where a
`Timeout` of the same delay would go (same instant, priority and insertion order), without
`Timeout.__init__`'s checks: the attributes it sets are the ones SimPy 4 gives a triggered
event (`env`, `callbacks`, `_ok`, `_value`).  pyproject pins `simpy<5` for this reason, and
tests/test_sched.py checks the ordering against real Timeouts.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import simpy
from simpy.core import NORMAL
from simpy.events import Event

_new = object.__new__


def call_later(env: simpy.Environment, delay_ns: int, fn: Callable[[Event], None],
               priority: int = NORMAL, value: Any = None) -> None:
    """Run `fn(event)` `delay_ns` from now (integer nanoseconds, >= 0)."""
    ev = _new(Event)
    ev.env = env
    ev.callbacks = [fn]
    ev._ok = True
    ev._value = value
    env.schedule(ev, priority, delay_ns)
