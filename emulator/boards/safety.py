"""Safety Processor: A/D subsystem on the force sensor, redundant encoders, relay permit, DPM."""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

from simpy.core import NORMAL
from simpy.events import Event

from emulator.boards.acc import wrap32
from emulator.boards.base import Board, DpmHalMixin, PlantClock
from emulator.dpm import DpmPort
from emulator.relay import MotorPowerRelay

_new_event = object.__new__


@dataclass(frozen=True)
class AdcConfig:
    """The force-sensor A/D subsystem: 6 channels converted in sequence after sample-and-hold."""

    bits: int = 12
    range_v: float = 10.0  # bipolar input range +-range_v
    conversion_ns: int = 60_000  # hold to last channel converted (6 x 10 us)


class SafetyBoard(DpmHalMixin, Board):
    """Implements `firmware.hal.SafetyHal`.  The A/D clock is the board's timer: at each edge the
    six analog channels are held, and `on_sample(counts)` runs when conversion completes."""

    def __init__(self, *args, plant: PlantClock, adc: AdcConfig, dpm: DpmPort,
                 relay: MotorPowerRelay, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._plant = plant
        self.adc = adc
        self.dpm = dpm
        self.relay = relay
        self._full = (1 << (adc.bits - 1)) - 1
        self._counts_per_volt = (1 << (adc.bits - 1)) / adc.range_v
        # Wire/register fault points.
        self.volt_faults: list[Callable[[list[float]], list[float]]] = []
        self.count_faults: list[Callable[[list[int]], list[int]]] = []
        self.encoder_faults: list[list[Callable[[int], int]]] = [[] for _ in range(5)]
        self._converting: deque[tuple[int, ...]] = deque()  # held samples being converted
        # Hot-path shortcuts: the plant's force sensor and the scheduler.
        self._sync = plant.sync
        self._sensor_volts = plant.plant.force_sensor_volts
        # The rail is discrete (the relay syncs the plant when its contacts move): no
        # integration step needed, so power_sensed() is the plant's power_rail() (a bool).
        self.power_sensed = plant.plant.power_rail
        self._conversion_ns = adc.conversion_ns

    @property
    def dpm(self) -> DpmPort:
        return self._dpm

    @dpm.setter
    def dpm(self, port: DpmPort) -> None:
        # The port's methods bound directly: they shadow DpmHalMixin's one-line delegations
        # (1 kHz path).  Re-bound whenever the port is replaced (tests put spies there).
        self._dpm = port
        self.dpm_read = port.read
        self.dpm_write = port.write
        self.dpm_sem_request = port.sem_request
        self.dpm_sem_release = port.sem_release

    def quantise(self, volts: list[float] | tuple[float, ...]) -> list[int]:
        """Bipolar two's-complement converter with clipping at the rails."""
        full, low, k = self._full, -self._full - 1, self._counts_per_volt
        out = []
        for v in volts:
            c = round(v * k)
            out.append(low if c < low else (full if c > full else c))
        return out

    def on_timer(self) -> None:
        self._sync()
        volts = self._sensor_volts()  # held at this A/D clock edge
        if self.volt_faults:
            volts = [float(v) for v in volts]
            for f in self.volt_faults:
                volts = f(volts)
        if self.count_faults:
            counts = self.quantise(volts)
            for f in self.count_faults:
                counts = f(counts)
            counts = tuple(counts)
        else:
            # quantise(volts), unrolled for the six channels (1 kHz path)
            full, low, k = self._full, -self._full - 1, self._counts_per_volt
            v0, v1, v2, v3, v4, v5 = volts
            c0, c1, c2 = round(v0 * k), round(v1 * k), round(v2 * k)
            c3, c4, c5 = round(v3 * k), round(v4 * k), round(v5 * k)
            counts = (low if c0 < low else (full if c0 > full else c0),
                      low if c1 < low else (full if c1 > full else c1),
                      low if c2 < low else (full if c2 > full else c2),
                      low if c3 < low else (full if c3 > full else c3),
                      low if c4 < low else (full if c4 > full else c4),
                      low if c5 < low else (full if c5 > full else c5))
        self._converting.append(counts)
        # A bare event, as a Timeout would be scheduled (same instant, priority and order),
        # with the attributes Event.__init__ and triggering would set.
        ev = _new_event(Event)
        ev.env = self.env
        ev.callbacks = [self._converted]
        ev._ok = True
        ev._value = None
        self._schedule(ev, NORMAL, self._conversion_ns)

    def start(self, firmware) -> None:
        super().start(firmware)
        self._on_sample = firmware.on_sample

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

    def power_sensed(self) -> bool:  # replaced per instance by the plant's power_rail (above)
        return bool(self._plant.plant.power_rail())  # discrete: no integration step needed



