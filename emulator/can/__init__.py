"""Bit-accurate virtual CAN bus (classic CAN 2.0A/2.0B) as a SimPy model.

See docs/can-bus.md.  Typical use::

    bus = CanBus(env, bitrate=1_000_000)
    ctrl = bus.attach("ACC1", on_receive=handler)      # handler(frame, t_ns)
    ctrl.send(Frame(0x181, b"\\x01\\x02"))
    bus.add_listener(writer)                          # can.Message per frame / error frame
"""

from .bus import ARB_PRIORITY, DEFAULT_EPOCH_NS, CanBus
from .controller import BUS_OFF, ERROR_ACTIVE, ERROR_PASSIVE, CanController
from .frame import (
    Frame,
    ack_slot_index,
    arbitration_key,
    crc15,
    eof_bits,
    frame_bits,
    stuffed_len,
)
from .hooks import DROP, BitError, BusHook, CorruptFrames, Delay, attach_babbler
from .message import SimMessage

__all__ = [
    "ARB_PRIORITY", "BUS_OFF", "DEFAULT_EPOCH_NS", "DROP", "ERROR_ACTIVE", "ERROR_PASSIVE",
    "BitError", "BusHook", "CanBus", "CanController", "CorruptFrames", "Delay", "Frame",
    "SimMessage", "ack_slot_index", "arbitration_key", "attach_babbler", "crc15", "eof_bits",
    "frame_bits", "stuffed_len",
]
