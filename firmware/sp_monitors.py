"""The Safety Processor's independent monitors besides the force thresholds (docs/safety.md).

Plain bookkeeping used by `firmware.safety.SafetyFirmware`; nothing here touches a HAL except
through the callbacks the SP passes in.

`TripLatches`  every monitor trip is latched under a name ("encoder_mismatch", "ACC2_silent",
               "ACC2_heartbeat", "sync_lost", "pc_watchdog"): it is reported once with its
               cause, holds the relay permit low (when that monitor trips the relay), and is
               released only when its cause is gone AND the motor power is off.  So good news
               from one source can never clear a condition another source raised (a silent ACC
               stays a trip while the other two report well), and the robot cannot be powered
               around a failed check: the operator's button is needed once everything is clean.
`EncoderCheck` per-axis distance + persistence window of the primary-vs-redundant cross-check.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from firmware.canopen import Emcy

# Error register bits of every SP trip: manufacturer specific (bit 7; Emcy adds bit 0).
TRIP_REGISTER_BITS = 0x80


@dataclass
class _Latch:
    relay: bool  # this trip holds the relay permit low
    cause_present: bool = True


class TripLatches:
    """Named latched trips.  `report(kind, **details)` logs an event, `emcy` is the node's
    EMCY producer (each trip is its own condition there, keyed by its name, so two trips
    with the same code and axis, such as two silent ACCs, are two EMCYs, and each release
    sends EMCY 0x0000), `changed()` re-evaluates the relay permit."""

    def __init__(self, report: Callable[..., None], emcy: Emcy,
                 changed: Callable[[], None]) -> None:
        self._report = report
        self._emcy = emcy
        self._changed = changed
        self.active: dict[str, _Latch] = {}
        self.holds_relay = False  # any active trip that holds the relay permit low

    def __contains__(self, name: str) -> bool:
        return name in self.active

    def trip(self, name: str, relay: bool, emcy: tuple[int, int, int],
             **details: object) -> bool:
        """Latch `name` (report and EMCY (code, axis, detail) once); True if it was not
        latched already.  A trip whose cause comes back before it was released is simply
        present again."""
        latch = self.active.get(name)
        if latch is not None:
            latch.cause_present = True
            return False
        self.active[name] = _Latch(relay)
        self._report(name, relay=relay, **details)
        code, axis, detail = emcy
        self._emcy.raise_error(code, TRIP_REGISTER_BITS, axis, detail, key=name)
        self._refresh()
        return True

    def cause_gone(self, name: str) -> None:
        """The monitored condition is healthy again (the trip stays until `release`)."""
        latch = self.active.get(name)
        if latch is not None:
            latch.cause_present = False

    def release(self, power_on: bool) -> None:
        """Release every trip whose cause is gone, but only while the motor power is off."""
        if power_on:
            return
        gone = [n for n, latch in self.active.items() if not latch.cause_present]
        for name in gone:
            del self.active[name]
            self._report(f"{name}_cleared")
            self._emcy.clear(key=name)  # EMCY 0x0000 with the register that remains
        if gone:
            self._refresh()

    def _refresh(self) -> None:
        self.holds_relay = any(latch.relay for latch in self.active.values())
        self._changed()


class EncoderCheck:
    """Primary (ACC report, motor side) against redundant (SP, output side) per axis.

    An axis is bad when |primary - redundant| > tolerance[i] on window[i] consecutive SYNCs;
    healthy again after window[i] consecutive good checks.  The tolerance covers the joint
    compliance at the amplifier's full torque plus both encoders' quantisation; the window
    keeps one disturbed report (a delayed frame) from tripping.
    """

    def __init__(self, tolerance: tuple[float, ...], window: tuple[int, ...]) -> None:
        self.tolerance = tolerance
        self.window = window
        self.bad = [0] * len(tolerance)
        self.good = [0] * len(tolerance)

    def check(self, i: int, diff: float) -> bool:
        """One comparison of axis i; True if the axis has now been bad for its window."""
        if abs(diff) > self.tolerance[i]:
            self.bad[i] += 1
            self.good[i] = 0
            return self.bad[i] >= self.window[i]
        self.bad[i] = 0
        self.good[i] += 1
        return False

    def all_clean(self) -> bool:
        """Every axis good for at least its window."""
        return all(g >= w for g, w in zip(self.good, self.window, strict=True))
