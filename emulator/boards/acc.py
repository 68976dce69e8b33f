"""Axis Control Card: servo interrupt, two encoder counters, two DACs and amplifier enables."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Final

import simpy

from emulator.boards.base import Board, Firmware, PlantClock
from emulator.boards.hwconfig import AccBoardConfig, ClockConfig
from emulator.probes import EventLog, ProbeRecorder

N_JOINTS: Final = 5  # plant axes 0..4 are joints with encoders; 5 is the spindle


def wrap32(v: int) -> int:
    """A 32-bit signed hardware counter."""
    return ((v + 0x8000_0000) & 0xFFFF_FFFF) - 0x8000_0000


class AccBoard(Board):
    """Implements `firmware.hal.AccHal` on top of the plant's motors and primary encoders."""

    def __init__(self, env: simpy.Environment, name: str, clock: ClockConfig, *, bus: Any,
                 events: EventLog, probes: ProbeRecorder, tx_queue_len: int = 32,
                 plant: PlantClock, axes: tuple[int, ...], hw: AccBoardConfig) -> None:
        super().__init__(env, name, clock, bus, events, probes, tx_queue_len)
        self._plant = plant
        self.axes = axes
        self.hw = hw
        self._volts_per_count = hw.dac_volts / ((1 << (hw.dac_bits - 1)) - 1)
        self._dac_max = (1 << (hw.dac_bits - 1)) - 1
        # Register-level fault points: counter value -> counter value, per channel.
        self.encoder_faults: list[list[Callable[[int], int]]] = [[], []]
        self.dac_faults: list[list[Callable[[int], int]]] = [[], []]
        self.dac_counts = [0, 0]
        self._dac_written = [False, False]
        # Observers of the amplifier enable wires, (ch, on) after each write (oracle taps).
        self.amp_enable_taps: list[Callable[[int, bool], None]] = []

    def start(self, firmware: Firmware) -> None:
        super().start(firmware)
        self.interrupt = firmware.on_tick  # the servo interrupt, without Board.on_timer's hop

    def read_encoder(self, ch: int) -> int:
        axis = self.axes[ch]
        if axis >= N_JOINTS:  # the spindle channel has no encoder wired: the counter stays 0
            return 0
        v = self._plant.sync().motor_encoder_counts(axis)
        for f in self.encoder_faults[ch]:
            v = f(v)
        return wrap32(v)

    def write_dac(self, ch: int, counts: int) -> None:
        top = self._dac_max
        counts = max(-top, min(top, int(counts)))   # the DAC's code range
        for f in self.dac_faults[ch]:
            counts = max(-top, min(top, int(f(counts))))
        if counts == self.dac_counts[ch] and self._dac_written[ch]:
            return  # the DAC holds its output: rewriting the same code changes nothing
        self.dac_counts[ch] = counts
        self._dac_written[ch] = True
        self._plant.sync().set_amp_input(self.axes[ch], counts * self._volts_per_count)

    def set_amp_enable(self, ch: int, on: bool) -> None:
        self._plant.sync().set_amp_enable(self.axes[ch], bool(on))
        for tap in self.amp_enable_taps:
            tap(ch, on)

    def power_ok(self) -> bool:
        # The rail changes only when the relay's contacts move (which syncs the plant first),
        # so reading it needs no integration step.
        return self._plant.plant.power_rail()
