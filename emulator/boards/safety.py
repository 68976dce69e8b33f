"""Safety Processor: A/D subsystem on the force sensor, redundant encoders, relay permit, DPM."""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from typing import Any, Protocol, cast

import simpy

from emulator.boards.acc import wrap32
from emulator.boards.base import DpmAccess, DpmBoard, Firmware, PlantClock
from emulator.boards.hwconfig import AdcConfig, ClockConfig
from emulator.probes import EventLog, ProbeRecorder
from emulator.relay import MotorPowerRelay
from emulator.sched import Timer, call_later


class SampleFirmware(Firmware, Protocol):
    """The SP's firmware: a board firmware with the A/D conversion-complete handler."""

    def on_sample(self, counts: tuple[int, ...]) -> None: ...


def _no_sample(_counts: tuple[int, ...]) -> None:
    """The conversion-complete handler before the firmware is installed: nothing runs."""


class SafetyBoard(DpmBoard):
    """Implements `firmware.hal.SafetyHal`.  The A/D clock is the board's timer: at each edge the
    six analog channels are held, and `on_sample(counts)` runs when conversion completes."""

    def __init__(self, env: simpy.Environment, name: str, clock: ClockConfig, *, bus: Any,
                 events: EventLog, probes: ProbeRecorder, tx_queue_len: int = 32,
                 plant: PlantClock, adc: AdcConfig, dpm: DpmAccess,
                 relay: MotorPowerRelay) -> None:
        super().__init__(env, name, clock, bus, events, probes, tx_queue_len, dpm=dpm)
        self._plant = plant
        self.adc = adc
        self.relay = relay
        self._full = (1 << (adc.bits - 1)) - 1
        self._counts_per_volt = (1 << (adc.bits - 1)) / adc.range_v
        # Wire/register fault points.
        self.volt_faults: list[Callable[[list[float]], list[float]]] = []
        self.count_faults: list[Callable[[list[int]], list[int]]] = []
        self.encoder_faults: list[list[Callable[[int], int]]] = [[] for _ in range(5)]
        self._converting: deque[tuple[int, ...]] = deque()  # held samples being converted
        self._conversion_ns = adc.conversion_ns
        # Conversion complete: one reused event while no other conversion is in flight (the
        # usual case, conversion time < A/D period), `call_later` for any that overlaps it.
        self._conversion = Timer(env, self._converted)
        self._on_sample: Callable[[tuple[int, ...]], None] = _no_sample

    def quantise(self, volts: list[float] | tuple[float, ...]) -> list[int]:
        """Bipolar two's-complement converter with clipping at the rails."""
        full, low, k = self._full, -self._full - 1, self._counts_per_volt
        return [min(full, max(low, round(v * k))) for v in volts]

    def on_timer(self) -> None:
        volts = self._plant.sync().force_sensor_volts()  # held at this A/D clock edge
        if self.volt_faults:
            wire = [float(v) for v in volts]
            for f in self.volt_faults:
                wire = f(wire)
            volts = tuple(wire)
        counts = self.quantise(volts)
        for g in self.count_faults:
            counts = g(counts)
        converting = self._converting
        converting.append(tuple(counts))
        if len(converting) == 1:  # nothing else in flight: the timer's event is free
            self._conversion.arm(self._conversion_ns)
        else:
            call_later(self.env, self._conversion_ns, self._converted)

    def start(self, firmware: Firmware) -> None:
        super().start(firmware)
        self._on_sample = cast(SampleFirmware, firmware).on_sample

    def _converted(self, _ev: object) -> None:
        counts = self._converting.popleft()
        if not self.halted:
            self._on_sample(counts)

    # -- SafetyHal ---------------------------------------------------------------------------
    def read_redundant_encoder(self, axis: int) -> int:
        v = self._plant.sync().output_encoder_counts(axis)
        for f in self.encoder_faults[axis]:
            v = f(v)
        return wrap32(v)

    def set_relay_permit(self, on: bool) -> None:
        self.relay.set_permit(bool(on))

    def power_sensed(self) -> bool:
        # The rail is discrete (the relay syncs the plant when its contacts move): no
        # integration step is needed to read it.
        return self._plant.plant.power_rail()
