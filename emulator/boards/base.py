"""What every board has: an oscillator-driven timer, a CAN controller, a log and probes."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import simpy

from emulator.can.frame import Frame
from emulator.clock import Oscillator
from emulator.probes import EventLog, ProbeRecorder
from emulator.sched import Timer


class Firmware(Protocol):
    def on_reset(self) -> None: ...
    def on_tick(self) -> None: ...
    def on_frame(self, can_id: int, data: bytes) -> None: ...


@dataclass(frozen=True)
class ClockConfig:
    """A board's oscillator: nominal period, frequency error and start phase."""

    period_ns: int
    ppm: float = 0.0
    phase_ns: int = 0
    boot_ns: int = 5_000_000  # reset released to first instruction (boot-up frame follows)

    def __post_init__(self) -> None:
        if self.period_ns <= 0:
            raise ValueError(f"period_ns: must be positive, got {self.period_ns}")
        if not -1000.0 <= self.ppm <= 1000.0:
            raise ValueError(f"ppm: {self.ppm} is not a crystal's error (|ppm| <= 1000)")
        if self.phase_ns < 0:
            raise ValueError(f"phase_ns: must be >= 0, got {self.phase_ns}")
        if self.boot_ns < 0:
            raise ValueError(f"boot_ns: must be >= 0, got {self.boot_ns}")

    def oscillator(self) -> Oscillator:
        return Oscillator(self.period_ns, self.ppm, self.phase_ns)


class PlantClock:
    """Brings the plant to the current simulated instant before anyone samples or drives it."""

    __slots__ = ("env", "plant", "_t")

    def __init__(self, env: simpy.Environment, plant: Any) -> None:
        self.env = env
        self.plant = plant
        self._t = -1

    def sync(self) -> Any:
        # Every encoder read, DAC write and A/D sample comes through here (the hottest path).
        now = self.env._now  # the property costs a call on the hottest path of the emulator
        if now != self._t:
            self.plant.advance_to(now)
            self._t = now
        return self.plant


class DpmHalMixin:
    """The DPM side of a board's HAL, delegated to its port (`self.dpm`)."""

    dpm: Any

    def dpm_read(self, addr: int, n: int) -> list[int]:
        return self.dpm.read(addr, n)

    def dpm_write(self, addr: int, words: list[int]) -> None:
        self.dpm.write(addr, words)

    def dpm_sem_request(self, sem: int) -> bool:
        return self.dpm.sem_request(sem)

    def dpm_sem_release(self, sem: int) -> None:
        self.dpm.sem_release(sem)


class Board:
    """Base hardware model.  Subclasses add their registers and implement their HAL."""

    def __init__(self, env: simpy.Environment, name: str, clock: ClockConfig, bus: Any,
                 events: EventLog, probes: ProbeRecorder, tx_queue_len: int = 32) -> None:
        self.env = env
        self.name = name
        self.clock = clock
        self.osc = clock.oscillator()
        self.ctrl = bus.attach(name, on_receive=self._on_frame, tx_queue_len=tx_queue_len)
        self.events = events
        self.probes = probes
        self.firmware: Firmware | None = None
        self.halted = False  # CPU stopped (crash fault): no handler runs
        self.tick_hooks: list[Callable[[], None]] = []  # run at each oscillator tick (probes)
        self._n = 0
        self._timer = Timer(env, self._fire)  # the timer interrupt, re-armed every tick

    # -- life cycle --------------------------------------------------------------------------
    def start(self, firmware: Firmware) -> None:
        """Install the firmware; reset is released after the boot delay, then the timer runs."""
        self.firmware = firmware
        ev = self.env.timeout(self.clock.boot_ns)
        ev.callbacks.append(self._boot)

    def _boot(self, _ev: simpy.Event) -> None:
        self.report("boot")
        self.firmware.on_reset()
        # First tick: the first oscillator edge after boot.
        now = self.env.now
        period = self.osc.period_ns
        self._n = max(0, (now - self.osc.phase_ns) // period + 1)
        self._arm()

    def tick_time(self, n: int) -> int:
        """True time of timer tick n (subclasses add interrupt latency)."""
        return self.osc.tick_time(n)

    def _arm(self) -> None:
        delay = self.tick_time(self._n) - self.env._now
        self._timer.arm(delay if delay > 0 else 0)

    def _fire(self, _ev: simpy.Event) -> None:
        self._n += 1
        if not self.halted:
            self.on_timer()
        # Observers of the oscillator (the ground-truth probe) keep running when the CPU has
        # crashed: a halted board must not blind the oracles.
        for hook in self.tick_hooks:
            hook()
        self._arm()

    def on_timer(self) -> None:
        """The timer interrupt: by default the firmware's tick handler."""
        self.firmware.on_tick()

    def _on_frame(self, frame: Frame, _t_ns: int) -> None:
        if not self.halted and self.firmware is not None:
            self.firmware.on_frame(frame.can_id, frame.data)

    # -- BoardHal ----------------------------------------------------------------------------
    def now_ns(self) -> int:
        return self.osc.local_time(self.env._now)

    def can_send(self, can_id: int, data: bytes) -> bool:
        return self.ctrl.send(Frame(can_id, bytes(data)))

    def can_accept(self, can_ids: frozenset[int]) -> None:
        self.ctrl.accept = frozenset(can_ids)

    def report(self, kind: str, **details: Any) -> None:
        self.events.add(self.env.now, self.name, kind, details)

    def probe(self, name: str, value: float) -> None:
        self.probes.record(f"{self.name}.{name}", self.env.now, value)
