"""Industrial PC: the 18.2 ms real-time timer with interrupt latency, compute time and overrun
(the timing models are in `emulator.timing`), a CAN controller, a DPM port and the operator's
pendant."""

from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np
import simpy

from emulator.boards.base import DpmAccess, DpmBoard
from emulator.boards.hwconfig import ClockConfig
from emulator.can.frame import Frame
from emulator.probes import EventLog, ProbeRecorder
from emulator.timing import RtTimerConfig, RtTiming
from firmware.canmatrix import SYNC_ID


class PcBoard(DpmBoard):
    """Implements `firmware.hal.PcHal`."""

    def __init__(self, env: simpy.Environment, name: str, clock: ClockConfig, *, bus: Any,
                 events: EventLog, probes: ProbeRecorder, tx_queue_len: int = 32,
                 dpm: DpmAccess, rt: RtTimerConfig, rng: np.random.Generator,
                 compute_rng: np.random.Generator) -> None:
        super().__init__(env, name, clock, bus, events, probes, tx_queue_len, dpm=dpm)
        self.rt = rt
        self.timing = RtTiming(rt, rng, compute_rng)  # latency and compute draws
        self.pendant: deque[Any] = deque()
        self._in_tick = False
        self._held: list[Frame] = []
        self._busy_until = 0
        self.extra_compute_ns = 0  # fault point: overrun / hang
        self.overruns = 0
        self.tx_dropped = 0

    def tick_time(self, n: int) -> int:
        t = self.osc.tick_time(n) + self.timing.latency_ns(n)
        if t < self._busy_until:
            self.overruns += 1
            self.report("rt_overrun", late_ns=self._busy_until - t)
            t = self._busy_until
        return t

    def on_timer(self) -> None:
        compute = self.timing.compute_ns() + self.extra_compute_ns
        self._busy_until = self._sim._now + compute
        self._in_tick = True
        try:
            self._installed().on_tick()
        finally:
            self._in_tick = False
        if self._held:
            frames, self._held = self._held, []
            ev = self.env.timeout(compute)
            ev.callbacks.append(lambda _e: self._release(frames))

    def _release(self, frames: list[Frame]) -> None:
        for f in frames:
            if not self.ctrl.send(f):  # TX queue full or bus-off: the driver's write failed
                self.tx_dropped += 1
                self.report("can_tx_dropped", can_id=f.can_id, state=self.ctrl.state)

    def can_send(self, can_id: int, data: bytes) -> bool:
        frame = Frame(can_id, bytes(data))
        if self._in_tick and can_id != SYNC_ID:
            self._held.append(frame)
            return True
        return self.ctrl.send(frame)

    # -- PcHal -------------------------------------------------------------------------------

    def pendant_poll(self) -> Any | None:
        return self.pendant.popleft() if self.pendant else None
