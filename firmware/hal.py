"""The hardware abstraction each board's firmware is written against.

Firmware objects receive one of these at construction and touch their board only through it.
The emulator's board models implement them (`emulator/boards/*`); unit tests use fakes.
Every method is instantaneous in simulated time from the firmware's point of view; the
hardware model decides when the effect reaches a wire (bus arbitration, DPM access time ...).

Handlers the hardware calls on the firmware (interrupt-driven, bounded work each):
    on_reset()                      power-on / reset of the board
    on_tick()                       the board's timer interrupt (servo, RT loop)
    on_frame(can_id, data)          a CAN frame was received (after the controller's filter)
    on_sample(counts)               A/D conversion complete (Safety Processor)
"""

from __future__ import annotations

from typing import Any, Protocol


class BoardHal(Protocol):
    """What every board offers."""

    def now_ns(self) -> int:
        """The board's own clock (its oscillator, with its ppm error), in nanoseconds."""

    def can_send(self, can_id: int, data: bytes) -> bool:
        """Queue a standard-id data frame in the CAN controller; False if the queue is full
        or the controller is bus-off."""

    def can_accept(self, can_ids: frozenset[int]) -> None:
        """Program the controller's acceptance filter: from now on only standard-id frames
        with these identifiers raise a receive interrupt (the controller still acknowledges
        and counts every frame on the bus, as a hardware filter does)."""

    def report(self, kind: str, **details: Any) -> None:
        """An entry in the board's event log (what a console or log port would show)."""

    def probe(self, name: str, value: float) -> None:
        """Record a named sample of a firmware variable at the current instant."""


class AccHal(BoardHal, Protocol):
    """Axis Control Card: two channels of encoder counter, DAC and amplifier enable."""

    def read_encoder(self, ch: int) -> int:
        """Primary (motor-shaft) encoder counter of channel ch, signed 32-bit, wraps."""

    def write_dac(self, ch: int, counts: int) -> None:
        """Amplifier command of channel ch, signed 16-bit DAC counts (full scale +-10 V)."""

    def set_amp_enable(self, ch: int, on: bool) -> None:
        """Amplifier enable line of channel ch."""

    def power_ok(self) -> bool:
        """Amplifier power rail sensed live (after the motor power relay)."""


class SafetyHal(BoardHal, Protocol):
    """Safety Processor: force-sensor A/D, redundant encoders, relay permit, DPM port."""

    def read_redundant_encoder(self, axis: int) -> int:
        """Redundant (output-shaft) encoder counter of axis 0..4, signed 32-bit, wraps."""

    def set_relay_permit(self, on: bool) -> None:
        """The relay permit line: the relay can close (operator button) only while it is high;
        dropping it opens the relay."""

    def power_sensed(self) -> bool:
        """Motor power rail is live."""

    def dpm_read(self, addr: int, n: int) -> list[int]:
        """Read n 16-bit words from the dual-port memory starting at word addr."""

    def dpm_write(self, addr: int, words: list[int]) -> None:
        """Write 16-bit words to the dual-port memory starting at word addr."""

    def dpm_sem_request(self, sem: int) -> bool:
        """Request hardware semaphore sem; True if granted to this port."""

    def dpm_sem_release(self, sem: int) -> None:
        """Release hardware semaphore sem."""


class PcHal(BoardHal, Protocol):
    """Industrial PC: RT timer, CAN controller, DPM port, operator pendant."""

    def dpm_read(self, addr: int, n: int) -> list[int]: ...

    def dpm_write(self, addr: int, words: list[int]) -> None: ...

    def dpm_sem_request(self, sem: int) -> bool: ...

    def dpm_sem_release(self, sem: int) -> None: ...

    def pendant_poll(self) -> Any | None:
        """Next operator command (a firmware.commands object) or None."""
