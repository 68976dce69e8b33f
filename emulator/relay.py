"""The motor power relay: a contactor between the amplifier supply and the amplifiers.

Wiring (as on the robot): the coil can only pick up while the Safety Processor's permit line
is high AND the operator presses the power-on button; once closed it holds through its own
auxiliary contact while the permit stays high.  Dropping the permit opens the contacts after
the contact-opening delay.  The PC has no wire to the relay at all, so it can never close it.
A welded contact keeps the rail live whatever the coil does.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import simpy


@dataclass(frozen=True)
class RelayConfig:
    """Contactor timing."""

    close_delay_ns: int = 15_000_000  # coil pick-up and contact bounce settle
    open_delay_ns: int = 8_000_000  # coil drop-out to contacts apart

    def __post_init__(self) -> None:
        for name in ("close_delay_ns", "open_delay_ns"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name}: must be >= 0, got {getattr(self, name)}")


class MotorPowerRelay:
    """Drives `set_rail(on)` (the plant's power rail) from the permit line and the button."""

    def __init__(self, env: simpy.Environment, cfg: RelayConfig,
                 set_rail: Callable[[bool], None],
                 on_event: Callable[[str, dict], None]) -> None:
        self.env = env
        self.cfg = cfg
        self._set_rail = set_rail
        self._on_event = on_event
        self.permit = False
        self.coil = False  # coil energised (held through aux contact)
        self.contacts_closed = False
        self.welded = False
        self._gen = 0  # invalidates a pending contact change when the coil changes again

    def set_permit(self, on: bool) -> None:
        """The Safety Processor's permit line."""
        if on == self.permit:
            return
        self.permit = on
        if not on and self.coil:
            self.coil = False
            self._schedule(False, self.cfg.open_delay_ns)

    def press_button(self) -> bool:
        """The operator's power-on button; True if the coil picked up."""
        self._on_event("button", {"permit": self.permit})
        if self.permit and not self.coil:
            self.coil = True
            self._schedule(True, self.cfg.close_delay_ns)
            return True
        return False

    def press_stop(self) -> None:
        """The operator's power-off button, in series with the coil: drops it."""
        if self.coil:
            self.coil = False
            self._schedule(False, self.cfg.open_delay_ns)

    def weld(self) -> None:
        """Fault: the contacts weld in their present (or next closed) state."""
        self.welded = True

    def _schedule(self, closed: bool, delay_ns: int) -> None:
        self._gen += 1
        gen = self._gen
        ev = self.env.timeout(delay_ns)
        ev.callbacks.append(lambda _ev: self._contacts(closed, gen))

    def _contacts(self, closed: bool, gen: int) -> None:
        if gen != self._gen or closed == self.contacts_closed:
            return
        if not closed and self.welded:
            self._on_event("relay_welded", {})
            return
        self.contacts_closed = closed
        self._set_rail(closed)
        self._on_event("power_on" if closed else "relay_open", {})
