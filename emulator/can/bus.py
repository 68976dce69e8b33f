"""The virtual CAN bus: bit-timed frames, arbitration, error frames, bus-off recovery.

SimPy time is integer nanoseconds.  A successful frame costs two bare SimPy events: the
arbitration at bus idle (which also starts the frame, SOF) and the end of EOF (delivery to
receivers and listeners, which schedules the next arbitration at the end of intermission).
An error costs one event at the end of the error delimiter instead of the EOF event.

Arbitration runs at ``ARB_PRIORITY`` (2), lower than SimPy's NORMAL (1) and URGENT (0):
SimPy orders events at one instant by priority first, so every process and callback that
runs at the instant of bus idle (timeouts, interrupts, frame deliveries) has queued its
frames before the bus picks the winner.  That is how frames queued "at the same instant"
all take part.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, cast

import can
import simpy
from simpy.core import NORMAL
from simpy.events import Event

from emulator.clock import DEFAULT_EPOCH_NS
from emulator.sched import Queue, SimClock, Timer

from .bitrate import bit_time_ns
from .controller import (
    BUS_OFF,
    ERROR_ACTIVE,
    ERROR_PASSIVE,
    CanController,
    ReceiveCallback,
    StateCallback,
)
from .errmsg import bus_off_message, error_frame_message, level_message, restarted_message
from .frame import Frame, eof_bits, stuffed_len
from .message import SimMessage, frame_message
from .verdicts import BitError

ARB_PRIORITY = 2
"""SimPy priority of the arbitration event: after NORMAL, see the module docstring."""

ERROR_FLAG_BITS = 6
ECHO_FLAG_BITS = 12  # a local error: primary flag + the other nodes' flags (upper bound)
ERROR_DELIMITER_BITS = 8
INTERMISSION_BITS = 3
SUSPEND_BITS = 8
RECOVERY_SEQUENCES = 128
RECOVERY_SEQ_BITS = 11

Listener = Callable[[SimMessage], Any]


class CanBus:
    """A classic CAN bus shared by the controllers attached to it.

    ``bitrate`` is classic CAN (10 k..1 M bit/s) and divides 1e9 exactly so a bit is an
    integer number of nanoseconds (125 k, 250 k, 500 k, 800 k, 1 M ... are fine;
    `emulator.can.bitrate` is the one rule).  ``epoch_ns`` is added to simulated time in
    listener timestamps.
    """

    def __init__(self, env: simpy.Environment, bitrate: object = 1_000_000,
                 epoch_ns: int = DEFAULT_EPOCH_NS, name: str = "can0") -> None:
        self.bit_ns = bit_time_ns(bitrate)  # ValueError naming a bad rate (or a float)
        self.env = env
        self._sim = cast(SimClock, env)
        self._events = Queue(env)
        # One arbitration, frame or error frame at a time: one reused event each (`Timer`),
        # except for an arbitration planned while a superseded one is still queued.
        self._arb_timer = Timer(env, self._arbitrate, ARB_PRIORITY)
        self._arbitrate_cb: Callable[[Event], None] = self._arbitrate
        self._eof_timer = Timer(env, self._end_of_frame)
        self._eoe_timer = Timer(env, self._end_of_error)
        self.bitrate = cast(int, bitrate)  # an int bit_time_ns accepted
        self.epoch_ns = int(epoch_ns)
        self.name = name
        self.controllers: list[CanController] = []
        self._listeners: list[Listener] = []
        self.queue_hooks: list[Callable[..., Any]] = []
        self._wire_hooks: list[Callable[..., Any]] = []
        self._rx_hooks: list[Callable[..., Any]] = []
        self._n_live = 0  # controllers not bus-off
        self._one_shot = False  # some controller is single-shot (arbitration losers drop)
        # Bus-off controllers -> [start of the recessive stretch being counted, 11-bit
        # sequences banked, token of the planned recovery event].
        self._bus_off: dict[CanController, list[int]] = {}
        self._recovery_token = 0
        # Bus idle: no frame, error frame or intermission in progress.
        self._idle = True
        self._arb_token = 0
        self._arb_at = -1  # instant of the pending arbitration event, -1 if none
        # Start of the current (or, during a frame, the next) stretch of recessive bits;
        # bus-off nodes count 11-bit recessive sequences in these stretches.
        self._run_start = 0
        # The transmission in progress.
        self._tx: CanController | None = None
        self._frame: Frame | None = None
        self._t_sof = 0
        self._rx_fail: CanController | None = None  # passive receiver with a local error
        self._err: tuple[Any, ...] | None = None
        # Statistics (bits include intermission; error frames include flag+delimiter+IFS).
        self.frames_ok = 0
        self.error_frames = 0
        self.busy_bits = 0

    # --- public API -------------------------------------------------------------------------

    def attach(self, name: str, on_receive: ReceiveCallback | None = None,
               tx_queue_len: int = 32, on_tx_done: ReceiveCallback | None = None,
               on_state_change: StateCallback | None = None,
               one_shot: bool = False) -> CanController:
        """Attach a controller.  ``on_receive(frame, t_ns)`` runs at the end of EOF of every
        frame another node sends; ``on_tx_done(frame, t_ns)`` at the end of EOF of each of its
        own successful frames; ``on_state_change(old, new, t_ns)`` on ISO state changes.
        ``one_shot``: single-shot transmission (SocketCAN's CAN_CTRLMODE_ONE_SHOT): a frame
        that loses arbitration or fails with an error is dropped, never retransmitted."""
        if any(c.name == name for c in self.controllers):
            raise ValueError(f"a controller named {name!r} is already on bus {self.name}")
        ctrl = CanController(self, name, len(self.controllers), on_receive, tx_queue_len,
                             on_tx_done, on_state_change, one_shot)
        self._one_shot |= one_shot
        self.controllers.append(ctrl)
        self._n_live += 1
        return ctrl

    def add_listener(self, listener: Listener | can.Listener) -> None:
        """Receive every frame and error frame as a `SimMessage` (a python-can Listener such
        as a writer works too)."""
        cb = listener.on_message_received if isinstance(listener, can.Listener) else listener
        self._listeners.append(cb)

    def add_hook(self, hook: object) -> None:
        """Install a fault-injection hook (see `emulator.can.hooks`)."""
        found = False
        for attr, hooks in (("on_queue", self.queue_hooks), ("on_wire", self._wire_hooks),
                            ("on_receive", self._rx_hooks)):
            fn = getattr(hook, attr, None)
            if fn is not None:
                hooks.append(fn)
                found = True
        if not found:
            raise TypeError(f"{hook!r} has none of on_queue, on_wire, on_receive")

    def remove_hook(self, hook: object) -> None:
        """Uninstall a hook added with `add_hook`."""
        for attr, hooks in (("on_queue", self.queue_hooks), ("on_wire", self._wire_hooks),
                            ("on_receive", self._rx_hooks)):
            fn = getattr(hook, attr, None)
            if fn is not None and fn in hooks:
                hooks.remove(fn)

    def call_at(self, t_ns: int, fn: Callable[[Event], None],
                priority: int = NORMAL) -> None:
        """Run ``fn(event)`` at absolute simulated time ``t_ns`` (one bare event)."""
        self._call(t_ns - self.now_ns(), priority, fn)

    @property
    def idle(self) -> bool:
        """True while nothing (frame, error frame, intermission) occupies the bus."""
        return self._idle

    def bits_to_ns(self, bits: int) -> int:
        """Duration of ``bits`` bit times."""
        return bits * self.bit_ns

    # --- scheduling -------------------------------------------------------------------------

    def now_ns(self) -> int:
        """Simulated time: integer nanoseconds (`emulator.sched.SimClock`)."""
        return self._sim._now

    def _call(self, delay: int, priority: int, fn: Callable[[Event], None],
              value: Any = None) -> None:
        self._events.call_later(delay, fn, priority, value)

    def request_arbitration(self) -> None:
        """A frame was queued: if the bus is idle, arbitrate at this instant."""
        if self._idle:
            if self._arb_at != self.now_ns():
                # Supersedes a later arbitration planned for a suspended passive node.
                self._arbitrate_after(0)

    def _arbitrate_after(self, delay: int) -> None:
        """Plan the arbitration `delay` from now; one planned earlier becomes stale (its
        token no longer matches)."""
        self._arb_token += 1
        self._arb_at = self.now_ns() + delay
        if self._arb_timer.pending:  # a stale one still queued: this one gets its own event
            self._call(delay, ARB_PRIORITY, self._arbitrate_cb, self._arb_token)
        else:
            self._arb_timer.arm(delay, self._arb_token)

    # --- arbitration and SOF ----------------------------------------------------------------

    def _arbitrate(self, ev: Event) -> None:
        if ev._value != self._arb_token:
            return  # superseded
        self._arb_at = -1
        now = self.now_ns()
        best: CanController | None = None
        best_key = 0
        wait = -1
        for c in self.controllers:
            q = c.queue
            if q and c.state is not BUS_OFF:
                if c.suspend_until > now:
                    # Passive node in "suspend transmission": it may only start later.
                    if wait < 0 or c.suspend_until < wait:
                        wait = c.suspend_until
                    continue
                key = q[0][0]
                if best is None or key < best_key:  # equal keys: first attached wins
                    best, best_key = c, key
        if best is None:
            self._idle = True
            if wait >= 0:
                self._arbitrate_after(wait - now)
            return
        if self._one_shot:
            for c in self.controllers:  # single-shot losers of this arbitration drop
                if (c.one_shot and c is not best and c.queue and c.state is not BUS_OFF
                        and c.suspend_until <= now):
                    c.drop_head()
        self._idle = False
        self._start(best, now)

    def _start(self, tx: CanController, t0: int) -> None:
        # Take the frame out of the queue while it is on the wire: a higher-priority frame
        # queued meanwhile must not be mistaken for it.  An error puts it back (retransmission).
        frame = tx.take_head()
        n_eof = eof_bits(frame)
        bit = self.bit_ns
        self._tx = tx
        self._frame = frame
        self._t_sof = t0
        err: BitError | None = None
        if self._wire_hooks:
            for hook in self._wire_hooks:
                err = hook(tx, frame, t0, n_eof)
                if err is not None:
                    break
        ack_error = False
        if err is None and self._n_live < 2:
            # Nobody else can drive the ACK slot dominant.
            err = BitError(n_eof - 9, "tx", "ack")
            ack_error = True
        if err is not None:
            run_next = self._plan_error(tx, frame, t0, n_eof, err, ack_error)
        else:
            self._rx_fail = None
            # The closing recessive stretch starts at the ACK delimiter (ACK slot is dominant).
            run_next = t0 + (n_eof - 8) * bit
            self._eof_timer.arm(n_eof * bit)
        if self._bus_off:
            self._recessive_break(t0, run_next)
        self._run_start = run_next

    # --- successful frame -------------------------------------------------------------------

    def _end_of_frame(self, ev: Event) -> None:
        t = self.now_ns()
        tx = self._tx
        frame = self._frame
        assert tx is not None and frame is not None
        tx.tx_succeeded(t)
        fail = self._rx_fail
        rx_hooks = self._rx_hooks
        for r in self.controllers:
            if r is tx or r.state is BUS_OFF:
                continue
            if r is fail:
                # Passive receiver that flagged a local error: it never gets this frame.
                r.rx_missed(t)
                continue
            r.rx_succeeded(t)
            cb = r.on_receive
            if cb is not None:
                if rx_hooks and not all(h(r, frame, t) for h in rx_hooks):
                    continue
                accept = r.accept
                if accept is not None and (frame.extended or frame.can_id not in accept):
                    continue  # the acceptance filter: no receive interrupt
                cb(frame, t)
        self.frames_ok += 1
        self.busy_bits += (t - self._t_sof) // self.bit_ns + INTERMISSION_BITS
        if self._listeners:
            msg = frame_message(frame, self.epoch_ns + t, self.name)
            for listener in self._listeners:
                listener(msg)
        if tx.on_tx_done is not None:
            tx.on_tx_done(frame, t)
        tx.suspend_if_passive(t, (INTERMISSION_BITS + SUSPEND_BITS) * self.bit_ns)
        self._arbitrate_after(INTERMISSION_BITS * self.bit_ns)

    # --- errors -----------------------------------------------------------------------------

    def _plan_error(self, tx: CanController, frame: Frame, t0: int, n_eof: int,
                    err: BitError, ack_error: bool) -> int:
        """Work out the error frame caused by ``err``; return the recessive-stretch start."""
        bit = self.bit_ns
        k = err.bit
        if not 0 <= k <= n_eof - 2:
            raise ValueError(f"error bit {k} outside 0..{n_eof - 2} (SOF..last-but-one EOF bit)")
        live = [c for c in self.controllers if c.state is not BUS_OFF]
        receivers = [c for c in live if c is not tx]
        det = err.detector
        first: CanController | None  # the node that detected it alone, None if everyone did
        if det == "all":
            first = None
        elif det == "tx" or det == tx.name:
            first = tx
        else:
            first = next((r for r in receivers if r.name == det), None)
            if first is None:
                # Named node absent or bus-off: nobody saw the error, the frame goes through.
                self._rx_fail = None
                self._eof_timer.arm(n_eof * bit)
                return t0 + (n_eof - 8) * bit
            if first.state is ERROR_PASSIVE:
                # A passive receiver's flag is recessive and cannot destroy the frame.
                self._rx_fail = first
                self._eof_timer.arm(n_eof * bit)
                return t0 + (n_eof - 8) * bit
        any_active = any(c.state is ERROR_ACTIVE for c in live)
        if first is None:
            flag = ERROR_FLAG_BITS
            dominant = any_active
        else:
            others_active = any(c.state is ERROR_ACTIVE for c in live if c is not first)
            dominant = first.state is ERROR_ACTIVE or others_active
            # The others see the primary flag (stuff/form error) and answer with their own:
            # only an error-active one answers dominant, so the echo (up to 12 dominant bits,
            # and the detector's +8) needs another error-active node.  Alone, or the others
            # all passive: one 6-bit flag.
            flag = ECHO_FLAG_BITS if others_active else ERROR_FLAG_BITS
        # Counter deltas (ISO 11898-1 fault confinement), applied at the end of the delimiter.
        deltas: list[tuple[CanController, int, int]] = []
        if ack_error and tx.state is ERROR_PASSIVE:
            deltas.append((tx, 0, 0))  # exception: passive transmitter, ACK error, no dominant
        else:
            deltas.append((tx, 8, 0))
        for r in receivers:
            inc = 1
            if r is first and flag == ECHO_FLAG_BITS:
                inc += 8  # dominant bit right after its own error flag
            deltas.append((r, 0, inc))
        flag_start = t0 + (k + 1) * bit
        flag_end = flag_start + flag * bit
        delim_end = flag_end + ERROR_DELIMITER_BITS * bit
        self._err = (err, ack_error, dominant, first, deltas, k)
        self._eoe_timer.arm(delim_end - t0)
        if dominant:
            return flag_end
        # Only recessive (passive) flags: the bus has been recessive since the flag started,
        # and for an ACK error since the CRC delimiter.
        return t0 + (n_eof - 10) * bit if ack_error else flag_start

    def _end_of_error(self, ev: Event) -> None:
        t = self.now_ns()
        tx = self._tx
        frame = self._frame
        assert tx is not None and frame is not None and self._err is not None
        err, ack_error, dominant, first, deltas, k = self._err
        self._err = None
        tx.attempt_failed()
        for c, dtec, drec in deltas:
            c.add_errors(dtec, drec)
        self.error_frames += 1
        self.busy_bits += (t - self._t_sof) // self.bit_ns + INTERMISSION_BITS
        if self._listeners:
            self._emit(error_frame_message(tx, frame, err, ack_error, dominant, k,
                                           self.epoch_ns + t, self.name))
        for c, _dtec, _drec in deltas:
            c.evaluate(t)
        tx.suspend_if_passive(t, (INTERMISSION_BITS + SUSPEND_BITS) * self.bit_ns)
        self._arbitrate_after(INTERMISSION_BITS * self.bit_ns)

    def _emit(self, msg: SimMessage) -> None:
        for listener in self._listeners:
            listener(msg)

    def controller_level(self, c: CanController, level: int, t: int) -> None:
        """A controller crossed a SocketCAN level (active/warning/passive)."""
        if self._listeners:
            self._emit(level_message(c, level, self.epoch_ns + t, self.name))

    # --- bus-off and recovery ---------------------------------------------------------------

    def controller_bus_off(self, c: CanController, t: int) -> None:
        old = c.went_bus_off()
        self._n_live -= 1
        self._bus_off[c] = [0, 0, 0]
        if self._listeners:
            self._emit(bus_off_message(c, self.epoch_ns + t, self.name))
        # Count 11-bit recessive sequences from the start of the stretch now in progress.
        self._plan_recovery(c, self._run_start)
        if c.on_state_change is not None:
            c.on_state_change(old, BUS_OFF, t)

    def _plan_recovery(self, c: CanController, stretch_start: int) -> None:
        watch = self._bus_off[c]
        watch[0] = stretch_start
        self._recovery_token += 1  # bus-wide: a stale event never matches a later episode
        watch[2] = self._recovery_token
        seq = RECOVERY_SEQ_BITS * self.bit_ns
        due = stretch_start + (RECOVERY_SEQUENCES - watch[1]) * seq
        # NORMAL priority: a node that recovers at the instant of bus idle joins arbitration.
        self._call(max(0, due - self.now_ns()), NORMAL, self._recovery_due, (c, watch[2]))

    def _recessive_break(self, t_sof: int, next_start: int) -> None:
        """SOF at ``t_sof`` ends a recessive stretch: bank whole 11-bit sequences."""
        seq = RECOVERY_SEQ_BITS * self.bit_ns
        for c, watch in self._bus_off.items():
            if t_sof > watch[0]:
                watch[1] += (t_sof - watch[0]) // seq
            self._plan_recovery(c, next_start)

    def _recovery_due(self, ev: Event) -> None:
        c, token = ev._value
        watch = self._bus_off.get(c)
        if watch is None or token != watch[2]:
            return  # a frame started in between: re-planned
        t = self.now_ns()
        del self._bus_off[c]
        self._n_live += 1
        c.recovered()
        if self._listeners:
            self._emit(restarted_message(self.epoch_ns + t, self.name))
        if c.on_state_change is not None:
            c.on_state_change(BUS_OFF, ERROR_ACTIVE, t)
        if c.queue:
            self.request_arbitration()


def stuffed_frame_ns(bus: CanBus, frame: Frame) -> int:
    """Nanoseconds from SOF to the end of the CRC sequence of ``frame`` on ``bus``."""
    return stuffed_len(frame) * bus.bit_ns
