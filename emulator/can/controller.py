"""A CAN controller on the virtual bus: TX queue by priority and ISO 11898-1 fault confinement.

The controller holds state; the bus (`emulator.can.bus`) drives all timing and calls back into
the controller at the simulated instants where counters change.
"""

from __future__ import annotations

from collections.abc import Callable
from heapq import heappush
from typing import TYPE_CHECKING

from .frame import Frame, arbitration_key
from .verdicts import DROP, Delay

if TYPE_CHECKING:
    from .bus import CanBus

ERROR_ACTIVE = "error_active"
ERROR_PASSIVE = "error_passive"
BUS_OFF = "bus_off"

WARNING_LIMIT = 96  # SocketCAN's "error warning" level (not an ISO state, only reported)
PASSIVE_LIMIT = 128
BUS_OFF_LIMIT = 255  # bus-off when TEC > 255

ReceiveCallback = Callable[[Frame, int], None]
StateCallback = Callable[[str, str, int], None]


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
        "_q", "_inflight", "_seq", "_delayed", "_level", "_suspend_until",
        "_boff_from", "_boff_count", "_boff_token",
    )

    def __init__(self, bus: CanBus, name: str, index: int,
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
        # Heap of (arbitration key, sequence, frame): lowest id first, FIFO among equal ids.
        self._q: list[tuple[int, int, Frame]] = []
        self._inflight: tuple[int, int, Frame] | None = None  # the frame on the wire
        self._seq = 0
        self._delayed = 0
        self._level = 0  # 0 active, 1 warning, 2 passive, 3 bus-off (SocketCAN's view)
        self._suspend_until = -1
        self._boff_from = 0
        self._boff_count = 0
        self._boff_token = 0

    def __repr__(self) -> str:
        return (f"CanController({self.name!r}, tec={self.tec}, rec={self.rec}, "
                f"state={self.state!r}, pending={len(self._q)})")

    # --- application side -------------------------------------------------------------------

    def send(self, frame: Frame) -> bool:
        """Queue a frame for transmission.  False if the queue is full or the node is bus-off."""
        # self.pending, inlined (every frame of every board passes here)
        if (self.state is BUS_OFF or len(self._q) + (self._inflight is not None) + self._delayed
                >= self.tx_queue_len):
            return False
        bus = self.bus
        if bus._queue_hooks:
            now = bus.env.now
            for hook in bus._queue_hooks:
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
        return len(self._q) + (self._inflight is not None)

    @property
    def warning(self) -> bool:
        """True when TEC or REC has reached the warning level (96), as SocketCAN reports."""
        return self.tec >= WARNING_LIMIT or self.rec >= WARNING_LIMIT

    # --- bus side ---------------------------------------------------------------------------

    def _enqueue(self, frame: Frame) -> None:
        heappush(self._q, (arbitration_key(frame), self._seq, frame))
        self._seq += 1
        self.bus._kick()

    def _delay(self, frame: Frame, delay_ns: int) -> None:
        self._delayed += 1

        def arrive(_ev: object) -> None:
            self._delayed -= 1
            self._enqueue(frame)

        self.bus.call_at(self.bus.env.now + max(0, int(delay_ns)), arrive)

    def _rx_success(self) -> None:
        """REC rule on a good reception: -1 from 1..127; from above 127 back to 127."""
        rec = self.rec
        if rec > PASSIVE_LIMIT - 1:
            self.rec = PASSIVE_LIMIT - 1
        elif rec:
            self.rec = rec - 1

    def _eval(self, t_ns: int) -> None:
        """Re-derive the state from the counters and report changes."""
        if self.state is BUS_OFF:
            return
        tec, rec = self.tec, self.rec
        if tec > BUS_OFF_LIMIT:
            self.bus._enter_bus_off(self, t_ns)
            return
        passive = tec >= PASSIVE_LIMIT or rec >= PASSIVE_LIMIT
        level = 2 if passive else (1 if tec >= WARNING_LIMIT or rec >= WARNING_LIMIT else 0)
        if level != self._level:
            self._level = level
            self.bus._report_level(self, level, t_ns)
        new = ERROR_PASSIVE if passive else ERROR_ACTIVE
        if new is not self.state:
            old, self.state = self.state, new
            if self.on_state_change is not None:
                self.on_state_change(old, new, t_ns)
