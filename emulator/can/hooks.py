"""Fault-injection hooks of the virtual CAN bus.

A hook is any object with one or more of these methods (all optional, see `BusHook`):

``on_queue(ctrl, frame, t_ns)``
    called in ``ctrl.send(frame)``; return ``None`` (unchanged), a `Frame` (replace, e.g. other
    data), `DROP` (the frame is lost; ``send`` still returns True, as the software would not
    know) or `Delay` (the frame enters the TX queue ``ns`` later, optionally replaced).
``on_wire(tx, frame, t_ns, eof_bits)``
    called at SOF of every transmission attempt (after arbitration); return ``None`` or a
    `BitError` to make the attempt fail at a given bit.  ``eof_bits`` is the frame's length up
    to the end of EOF, so a hook can pick a position.
``on_receive(rx, frame, t_ns)``
    called per receiving controller at end of EOF; return False to drop the frame in that
    controller (it was acknowledged on the wire, but the application never sees it: a lost
    interrupt or a full RX FIFO).

The bus sorts hooks into one list per method when they are added, so with no hook installed
the hot path pays one empty-list test per frame.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol, runtime_checkable

from .frame import Frame
from .verdicts import DROP, BitError, Delay, QueueVerdict

__all__ = ["DROP", "BitError", "BusHook", "CorruptFrames", "Delay", "QueueVerdict",
           "attach_babbler"]

if TYPE_CHECKING:
    from .bus import CanBus
    from .controller import CanController


@runtime_checkable
class BusHook(Protocol):
    """Documentation of the hook methods; a hook may implement any subset."""

    def on_queue(self, ctrl: CanController, frame: Frame, t_ns: int) -> QueueVerdict: ...

    def on_wire(self, tx: CanController, frame: Frame, t_ns: int,
                eof_bits: int) -> BitError | None: ...

    def on_receive(self, rx: CanController, frame: Frame, t_ns: int) -> bool: ...


class CorruptFrames:
    """Wire hook: make the next ``count`` attempts of matching frames fail at ``bit``.

    Matches frames sent by ``tx_name`` (any if None) with id ``can_id`` (any if None).
    """

    def __init__(self, count: int, bit: int = 20, detector: str = "tx", kind: str = "bit",
                 tx_name: str | None = None, can_id: int | None = None) -> None:
        self.remaining = count
        self.error = BitError(bit, detector, kind)
        self.tx_name = tx_name
        self.can_id = can_id

    def on_wire(self, tx: CanController, frame: Frame, t_ns: int,
                eof_bits: int) -> BitError | None:
        if self.remaining <= 0:
            return None
        if self.tx_name is not None and tx.name != self.tx_name:
            return None
        if self.can_id is not None and frame.can_id != self.can_id:
            return None
        self.remaining -= 1
        return self.error


def attach_babbler(bus: CanBus, name: str, can_id: int, data: bytes = b"",
                   extended: bool = False, start_ns: int = 0,
                   stop_ns: int | None = None) -> CanController:
    """Attach a babbling node: from ``start_ns`` to ``stop_ns`` it always has ``can_id`` queued.

    It refills its queue from the TX-done callback (end of EOF, before the next arbitration),
    so it competes in every arbitration; with a low id it starves everyone else.
    """
    frame = Frame(can_id, bytes(data), extended=extended)
    env = bus.env
    ctrl: CanController

    def refill(_frame: Frame, t_ns: int) -> None:
        if stop_ns is None or t_ns < stop_ns:
            ctrl.send(frame)

    ctrl = bus.attach(name, on_receive=None, on_tx_done=refill)

    def start(_ev: object) -> None:
        ctrl.send(frame)

    bus.call_at(max(start_ns, env.now), start)
    return ctrl
