"""Hook verdicts of the virtual CAN bus: a leaf module (no bus, no controller imports).

`DROP` and `Delay` are what an ``on_queue`` hook returns, `BitError` what an ``on_wire`` hook
returns (see `emulator.can.hooks`).  Both the controller and the bus import them from here.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

from .frame import Frame


class _Drop:
    __slots__ = ()

    def __repr__(self) -> str:
        return "DROP"


DROP: Final = _Drop()
"""`on_queue` verdict: the frame never reaches the TX queue."""


@dataclass(frozen=True, slots=True)
class Delay:
    """`on_queue` verdict: insert the frame into the TX queue ``ns`` nanoseconds later."""

    ns: int
    frame: Frame | None = None  # replacement, or None to keep the original


@dataclass(frozen=True, slots=True)
class BitError:
    """`on_wire` verdict: the attempt fails at stuffed bit ``bit`` (SOF = 0).

    ``detector`` is who sees it at that bit: ``"tx"`` (the transmitter, e.g. a bit error),
    ``"all"`` (every node at once, e.g. a form error seen by everyone) or the name of one
    receiving controller (a local error, e.g. a disturbed receiver).  ``kind`` only selects
    the SocketCAN error type reported (bit, bit0, bit1, stuff, form, crc, ack).
    """

    bit: int
    detector: str = "tx"
    kind: str = "bit"


QueueVerdict = Frame | _Drop | Delay | None
