"""`can.Message` stamped with integer simulated time, for trace listeners."""

from __future__ import annotations

import can

from .frame import Frame
from .socketcan import CAN_ERR_DLC


class SimMessage(can.Message):
    """A python-can message that also keeps the exact simulated instant.

    ``timestamp_ns`` is absolute (epoch + simulated ns); ``timestamp`` is the same instant in
    float seconds, which is what python-can's writers use.
    """

    __slots__ = ("timestamp_ns",)

    timestamp_ns: int

    def __init__(self, *args: object, timestamp_ns: int = 0, **kwargs: object) -> None:
        super().__init__(*args, **kwargs)  # type: ignore[arg-type]
        self.timestamp_ns = timestamp_ns


_new = object.__new__


def frame_message(frame: Frame, abs_ns: int, channel: str) -> SimMessage:
    """A received-data/remote-frame message; bypasses ``Message.__init__`` (hot path)."""
    m: SimMessage = _new(SimMessage)
    m.timestamp_ns = abs_ns
    m.timestamp = abs_ns / 1e9
    m.arbitration_id = frame.can_id
    m.is_extended_id = frame.extended
    m.is_remote_frame = frame.rtr
    m.is_error_frame = False
    m.channel = channel
    m.is_fd = False
    m.is_rx = True
    m.bitrate_switch = False
    m.error_state_indicator = False
    m.data = bytearray() if frame.rtr else bytearray(frame.data)
    m.dlc = frame.dlc
    return m


def error_message(err_class: int, data: bytes | bytearray, abs_ns: int,
                  channel: str) -> SimMessage:
    """A SocketCAN-style error frame: ``arbitration_id`` is the error class mask."""
    payload = bytearray(data).ljust(CAN_ERR_DLC, b"\0")[:CAN_ERR_DLC]
    return SimMessage(timestamp=abs_ns / 1e9, arbitration_id=err_class, is_extended_id=False,
                      is_error_frame=True, channel=channel, dlc=CAN_ERR_DLC, data=payload,
                      is_rx=True, timestamp_ns=abs_ns)
