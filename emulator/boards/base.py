"""What every board has: an oscillator-driven timer, a CAN controller, a log and probes."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol, cast

import simpy

from emulator.boards.hwconfig import ClockConfig
from emulator.can.frame import Frame
from emulator.probes import EventLog, ProbeRecorder
from emulator.sched import SimClock, Timer
from plant import Plant


class Firmware(Protocol):
    def on_reset(self) -> None: ...
    def on_tick(self) -> None: ...
    def on_frame(self, can_id: int, data: bytes) -> None: ...


class DpmAccess(Protocol):
    """A board's side of the dual-port memory (`emulator.dpm.DpmPort`, or a test's spy)."""

    def read(self, addr: int, n: int) -> list[int]: ...
    def write(self, addr: int, words: list[int]) -> None: ...
    def sem_request(self, sem: int) -> bool: ...
    def sem_release(self, sem: int) -> None: ...


class PlantClock:
    """Brings the plant to the current simulated instant before anyone samples or drives it."""

    __slots__ = ("env", "_sim", "plant", "_t")

    def __init__(self, env: simpy.Environment, plant: Plant) -> None:
        self.env = env
        self._sim = cast(SimClock, env)
        self.plant = plant
        self._t = -1

    def sync(self) -> Plant:
        # Every encoder read, DAC write and A/D sample comes through here (the hottest path).
        now = self._sim._now
        if now != self._t:
            self.plant.advance_to(now)
            self._t = now
        return self.plant


class Board:
    """Base hardware model.  Subclasses add their registers and implement their HAL."""

    def __init__(self, env: simpy.Environment, name: str, clock: ClockConfig, bus: Any,
                 events: EventLog, probes: ProbeRecorder, tx_queue_len: int = 32) -> None:
        self.env = env
        self._sim = cast(SimClock, env)
        self.name = name
        self.clock = clock
        self.osc = clock.oscillator()
        self.ctrl = bus.attach(name, on_receive=self._on_frame, tx_queue_len=tx_queue_len)
        self.events = events
        self.probes = probes
        self.firmware: Firmware | None = None
        self.halted = False  # CPU stopped (crash fault): no handler runs
        self.tick_hooks: list[Callable[[], None]] = []  # run at each oscillator tick (probes)
        # The timer interrupt's handler, called at each tick while the CPU runs: `on_timer`
        # unless a board installs a shorter path (AccBoard: the firmware's tick handler).  A
        # fault point: a lost interrupt replaces it for a while (pc.missed_ticks).
        self.interrupt: Callable[[], None] = self.on_timer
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
        self._installed().on_reset()
        # First tick: the first oscillator edge after boot.
        now = self._sim._now
        period = self.osc.period_ns
        self._n = max(0, (now - self.osc.phase_ns) // period + 1)
        self._arm()

    def tick_time(self, n: int) -> int:
        """True time of timer tick n (subclasses add interrupt latency)."""
        return self.osc.tick_time(n)

    def _installed(self) -> Firmware:
        fw = self.firmware
        if fw is None:
            raise RuntimeError(f"{self.name}: no firmware installed (Board.start)")
        return fw

    def _arm(self) -> None:
        delay = self.tick_time(self._n) - self._sim._now
        self._timer.arm(delay if delay > 0 else 0)

    def _fire(self, _ev: simpy.Event) -> None:
        self._n += 1
        if not self.halted:
            self.interrupt()
        # Observers of the oscillator (the ground-truth probe) keep running when the CPU has
        # crashed: a halted board must not blind the oracles.
        for hook in self.tick_hooks:
            hook()
        self._arm()

    def on_timer(self) -> None:
        """The timer interrupt: by default the firmware's tick handler."""
        self._installed().on_tick()

    def _on_frame(self, frame: Frame, _t_ns: int) -> None:
        fw = self.firmware
        if not self.halted and fw is not None:
            fw.on_frame(frame.can_id, frame.data)

    # -- BoardHal ----------------------------------------------------------------------------
    def now_ns(self) -> int:
        return self.osc.local_time(self._sim._now)

    def can_send(self, can_id: int, data: bytes) -> bool:
        return self.ctrl.send(Frame(can_id, bytes(data)))

    def can_accept(self, can_ids: frozenset[int]) -> None:
        self.ctrl.accept = frozenset(can_ids)

    def report(self, kind: str, **details: Any) -> None:
        self.events.add(self._sim._now, self.name, kind, details)

    def probe(self, name: str, value: float) -> None:
        self.probes.record(f"{self.name}.{name}", self._sim._now, value)


class DpmBoard(Board):
    """A board with a dual-port memory port (the SP and the PC): the DPM side of its HAL,
    delegated to the port `self.dpm` (replaceable: tests put spies there)."""

    def __init__(self, env: simpy.Environment, name: str, clock: ClockConfig, bus: Any,
                 events: EventLog, probes: ProbeRecorder, tx_queue_len: int = 32, *,
                 dpm: DpmAccess) -> None:
        super().__init__(env, name, clock, bus, events, probes, tx_queue_len)
        self.dpm = dpm

    def dpm_read(self, addr: int, n: int) -> list[int]:
        return self.dpm.read(addr, n)

    def dpm_write(self, addr: int, words: list[int]) -> None:
        self.dpm.write(addr, words)

    def dpm_sem_request(self, sem: int) -> bool:
        return self.dpm.sem_request(sem)

    def dpm_sem_release(self, sem: int) -> None:
        self.dpm.sem_release(sem)
