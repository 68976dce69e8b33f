"""A CAN controller on the virtual bus: TX queue by priority and ISO 11898-1 fault confinement.

The controller holds state; the bus (`emulator.can.bus`) drives all timing.  The two meet at
small seams, one each way: the controller uses only `BusPort` of its bus, and the bus uses
the controller's "bus side" (the attributes `queue`, `inflight`, `suspend_until`, `level`
and the methods below that section's comment), at the simulated instants where counters
change.  Neither touches the other's private state.
"""

from __future__ import annotations

from collections.abc import Callable
from heapq import heappop, heappush
from typing import Any, Protocol

import simpy

from .frame import Frame, arbitration_key
from .verdicts import DROP, Delay

ERROR_ACTIVE = "error_active"
ERROR_PASSIVE = "error_passive"
BUS_OFF = "bus_off"

WARNING_LIMIT = 96  # SocketCAN's "error warning" level (not an ISO state, only reported)
PASSIVE_LIMIT = 128
BUS_OFF_LIMIT = 255  # bus-off when TEC > 255

ReceiveCallback = Callable[[Frame, int], None]
StateCallback = Callable[[str, str, int], None]
QueueEntry = tuple[int, int, Frame]  # (arbitration key, sequence, frame)


class BusPort(Protocol):
    """What a controller uses of its bus (`CanBus` implements it)."""

    env: simpy.Environment
    queue_hooks: list[Callable[..., Any]]

    def now_ns(self) -> int:
        """Simulated time (integer nanoseconds)."""

    def call_at(self, t_ns: int, fn: Callable[[Any], None]) -> None:
        """Run ``fn(event)`` at absolute simulated time ``t_ns``."""

    def request_arbitration(self) -> None:
        """A frame was queued: arbitrate now if the bus is idle."""

    def controller_bus_off(self, ctrl: CanController, t_ns: int) -> None:
        """``ctrl`` went bus-off (TEC > 255): take it off the bus, plan its recovery."""

    def controller_level(self, ctrl: CanController, level: int, t_ns: int) -> None:
        """``ctrl`` crossed a SocketCAN level (0 active, 1 warning, 2 passive)."""


class CanController:
    """One node's CAN controller.  Create it with `CanBus.attach`, not directly.

    ``tec``/``rec`` are the ISO transmit/receive error counters, ``state`` one of
    ``"error_active"``, ``"error_passive"``, ``"bus_off"``.  Counters and state change at the
    end of the error delimiter of the error frame that caused them (documented in
    docs/can-bus.md).
    """

    __slots__ = (
        "bus", "name", "index", "on_receive", "on_tx_done", "on_state_change",
        "tx_queue_len", "tec", "rec", "state", "one_shot",
        "tx_ok", "rx_ok", "tx_errors", "rx_errors", "arb_lost", "tx_aborted",
        "queue", "inflight", "level", "suspend_until", "_seq", "_delayed", "accept",
    )

    def __init__(self, bus: BusPort, name: str, index: int,
                 on_receive: ReceiveCallback | None, tx_queue_len: int,
                 on_tx_done: ReceiveCallback | None,
                 on_state_change: StateCallback | None, one_shot: bool = False) -> None:
        if tx_queue_len < 1:
            raise ValueError("tx_queue_len must be at least 1")
        self.bus = bus
        self.name = name
        self.index = index
        self.on_receive = on_receive
        self.on_tx_done = on_tx_done
        self.on_state_change = on_state_change
        self.tx_queue_len = tx_queue_len
        self.tec = 0
        self.rec = 0
        self.state = ERROR_ACTIVE
        self.tx_ok = 0
        self.rx_ok = 0
        self.tx_errors = 0
        self.rx_errors = 0
        self.one_shot = one_shot
        self.arb_lost = 0  # single-shot frames dropped after losing arbitration
        self.tx_aborted = 0  # single-shot frames dropped after an error
        # Bus side.  Heap of (arbitration key, sequence, frame): lowest id first, FIFO among
        # equal ids; the frame on the wire is out of the heap until it succeeds or fails.
        self.queue: list[QueueEntry] = []
        self.inflight: QueueEntry | None = None
        self.level = 0  # 0 active, 1 warning, 2 passive, 3 bus-off (SocketCAN's view)
        self.suspend_until = -1  # a passive transmitter may not start before this instant
        self._seq = 0
        self._delayed = 0
        # Acceptance filter (the firmware programs it through its HAL): the standard ids whose
        # frames reach ``on_receive``; None accepts every frame.  Filtered frames are still
        # acknowledged and counted (REC), as in a controller's hardware filter.
        self.accept: frozenset[int] | None = None

    def __repr__(self) -> str:
        return (f"CanController({self.name!r}, tec={self.tec}, rec={self.rec}, "
                f"state={self.state!r}, pending={len(self.queue)})")

    # --- application side -------------------------------------------------------------------

    def send(self, frame: Frame) -> bool:
        """Queue a frame for transmission.  False if the queue is full or the node is bus-off."""
        # self.pending, inlined (every frame of every board passes here)
        if (self.state is BUS_OFF or len(self.queue) + (self.inflight is not None) + self._delayed
                >= self.tx_queue_len):
            return False
        bus = self.bus
        if bus.queue_hooks:
            now = bus.now_ns()
            for hook in bus.queue_hooks:
                verdict = hook(self, frame, now)
                if verdict is None:
                    continue
                if verdict is DROP:
                    return True
                if isinstance(verdict, Delay):
                    self._delay(verdict.frame or frame, verdict.ns)
                    return True
                frame = verdict
        self._enqueue(frame)
        return True

    @property
    def pending(self) -> int:
        """Frames waiting in the TX queue (including one being transmitted)."""
        return len(self.queue) + (self.inflight is not None)

    @property
    def warning(self) -> bool:
        """True when TEC or REC has reached the warning level (96), as SocketCAN reports."""
        return self.tec >= WARNING_LIMIT or self.rec >= WARNING_LIMIT

    # --- bus side ---------------------------------------------------------------------------

    def _enqueue(self, frame: Frame) -> None:
        heappush(self.queue, (arbitration_key(frame), self._seq, frame))
        self._seq += 1
        self.bus.request_arbitration()

    def _delay(self, frame: Frame, delay_ns: int) -> None:
        self._delayed += 1

        def arrive(_ev: object) -> None:
            self._delayed -= 1
            self._enqueue(frame)

        self.bus.call_at(self.bus.now_ns() + max(0, int(delay_ns)), arrive)

    # --- bus side: called by the bus at the instants where the counters change ----------

    def take_head(self) -> Frame:
        """Arbitration won: the head frame goes on the wire (out of the queue)."""
        entry = heappop(self.queue)
        self.inflight = entry
        return entry[2]

    def drop_head(self) -> None:
        """Single shot, arbitration lost: the head frame is dropped."""
        heappop(self.queue)
        self.arb_lost += 1

    def tx_succeeded(self, t_ns: int) -> None:
        """End of EOF of its own frame: TEC -1 and the state that follows (which decides
        `suspend_if_passive`)."""
        self.inflight = None
        self.tx_ok += 1
        if self.tec:
            self.tec -= 1
            if self.level:
                self.evaluate(t_ns)

    def suspend_if_passive(self, t_ns: int, suspend_ns: int) -> None:
        """After its own frame or error frame: a passive transmitter suspends transmission."""
        if self.state is ERROR_PASSIVE:
            self.suspend_until = t_ns + suspend_ns

    def rx_succeeded(self, t_ns: int) -> None:
        """Good reception: REC -1 from 1..127; from above 127 back to 127."""
        rec = self.rec
        if rec:
            self.rec = PASSIVE_LIMIT - 1 if rec > PASSIVE_LIMIT - 1 else rec - 1
            if self.level:
                self.evaluate(t_ns)
        self.rx_ok += 1

    def rx_missed(self, t_ns: int) -> None:
        """A passive receiver that flagged a local error misses the frame: REC +1."""
        self.rec += 1
        self.rx_errors += 1
        self.evaluate(t_ns)

    def attempt_failed(self) -> None:
        """Its frame failed: back into the queue at the same place (automatic
        retransmission), or dropped in single-shot mode."""
        if self.inflight is not None:
            if self.one_shot:
                self.tx_aborted += 1
            else:
                heappush(self.queue, self.inflight)
            self.inflight = None
        self.tx_errors += 1

    def add_errors(self, dtec: int, drec: int) -> None:
        """Counter changes of an error frame (the state follows in `evaluate`)."""
        self.tec += dtec
        self.rec += drec
        if drec:
            self.rx_errors += 1

    def went_bus_off(self) -> str:
        """The bus took it off; returns the state it left."""
        old, self.state = self.state, BUS_OFF
        self.level = 3
        return old

    def recovered(self) -> None:
        """128 x 11 recessive bits seen: error-active with both counters at 0."""
        self.tec = self.rec = 0
        self.level = 0
        self.suspend_until = -1
        self.state = ERROR_ACTIVE

    def evaluate(self, t_ns: int) -> None:
        """Re-derive the state from the counters and report changes."""
        if self.state is BUS_OFF:
            return
        tec, rec = self.tec, self.rec
        if tec > BUS_OFF_LIMIT:
            self.bus.controller_bus_off(self, t_ns)
            return
        passive = tec >= PASSIVE_LIMIT or rec >= PASSIVE_LIMIT
        level = 2 if passive else (1 if tec >= WARNING_LIMIT or rec >= WARNING_LIMIT else 0)
        if level != self.level:
            self.level = level
            self.bus.controller_level(self, level, t_ns)
        new = ERROR_PASSIVE if passive else ERROR_ACTIVE
        if new is not self.state:
            old, self.state = self.state, new
            if self.on_state_change is not None:
                self.on_state_change(old, new, t_ns)
