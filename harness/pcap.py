"""pcap traces with the SocketCAN link type, as python-can writer and reader plugins.

The file container (global header, record headers, nanosecond magic 0xa1b23c4d) is dpkt's
`dpkt.pcap.Writer` / `Reader`; the frame inside each record is ours, the layout of Linux's
`struct can_frame` that LINKTYPE_CAN_SOCKETCAN (227) defines:

    offset 0  can_id   u32, network byte order, with CAN_EFF_FLAG / CAN_RTR_FLAG / CAN_ERR_FLAG
    offset 4  len      u8, DLC 0..8 (8 for error frames)
    offset 5  pad, res0, res1 (zero)
    offset 8  data     8 bytes, zero padded

Error frames are SocketCAN error frames: can_id = CAN_ERR_FLAG | error class (the
`arbitration_id` of an error `can.Message` carries the class mask of linux/can/error.h) and
8 data bytes with the details.  Registered through the entry points
`can.io.message_writer` / `can.io.message_reader` (key `.pcap`), so `can.Logger("x.pcap")`
and `can.LogReader("x.pcap")` pick these classes.
"""

from __future__ import annotations

import struct
from collections.abc import Iterator
from decimal import Decimal
from typing import Any, BinaryIO

import can
import dpkt
from can.io.generic import BinaryIOMessageReader, BinaryIOMessageWriter
from can.typechecking import StringPathLike

LINKTYPE_CAN_SOCKETCAN = 227  # == dpkt.pcap.DLT_CAN_SOCKETCAN
CAN_EFF_FLAG = 0x80000000
CAN_RTR_FLAG = 0x40000000
CAN_ERR_FLAG = 0x20000000
CAN_SFF_MASK = 0x000007FF
CAN_EFF_MASK = 0x1FFFFFFF
CAN_ERR_MASK = 0x1FFFFFFF
CAN_ERR_BUSERROR = 0x00000080  # linux/can/error.h: bus error (may flood)
CAN_ERR_DLC = 8
CAN_MTU = 16  # sizeof(struct can_frame): the snap length of a classic CAN capture

_HEADER = struct.Struct(">IB3x")  # can_id (big-endian), len, pad, res0, res1
_NS = 1_000_000_000


class NsMessage(can.Message):
    """A `can.Message` that also carries its exact time, `timestamp_ns` (ns since the epoch).

    Same shape as the emulator's SimMessage, so readers and writers treat both alike.
    """

    __slots__ = ("timestamp_ns",)

    def __init__(self, *args: Any, timestamp_ns: int | None = None, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.timestamp_ns = (timestamp_ns if timestamp_ns is not None
                             else seconds_to_ns(self.timestamp))


def seconds_to_ns(ts: float | Decimal) -> int:
    """Float seconds -> integer ns, through the float's shortest decimal repr.

    A float read from a µs text log (1767225600.123456) has no exact binary value; its repr is
    the decimal the log held, so this returns exactly ...123456000 rather than ...123456001.
    """
    dec = ts if isinstance(ts, Decimal) else Decimal(repr(float(ts)))
    return int(round(dec * _NS))


def message_ns(msg: can.Message) -> int:
    """The message's time in integer ns: `timestamp_ns` when it has one, else its float."""
    ns = getattr(msg, "timestamp_ns", None)
    return int(ns) if ns is not None else seconds_to_ns(msg.timestamp or 0.0)


def pack_frame(msg: can.Message) -> bytes:
    """`msg` as a 16-byte SocketCAN `struct can_frame`."""
    if msg.is_fd:
        raise ValueError("CAN FD frames are not supported by the classic SocketCAN link type")
    if msg.is_error_frame:
        # A frame read from a format that drops the class (python-can's .log/.asc readers)
        # has class 0; say "bus error", which every error frame on the wire is.
        cls = (msg.arbitration_id & CAN_ERR_MASK) or CAN_ERR_BUSERROR
        can_id, length, data = CAN_ERR_FLAG | cls, CAN_ERR_DLC, bytes(msg.data)
    else:
        if msg.is_extended_id:
            can_id = CAN_EFF_FLAG | (msg.arbitration_id & CAN_EFF_MASK)
        else:
            can_id = msg.arbitration_id & CAN_SFF_MASK
        length = msg.dlc
        data = b"" if msg.is_remote_frame else bytes(msg.data)
        if msg.is_remote_frame:
            can_id |= CAN_RTR_FLAG
    if length > 8 or len(data) > 8:
        raise ValueError(f"classic CAN frame longer than 8 bytes (id 0x{msg.arbitration_id:X})")
    return _HEADER.pack(can_id, length) + data.ljust(8, b"\0")


def unpack_frame(buf: bytes, timestamp_ns: int, channel: Any = None) -> NsMessage:
    """A SocketCAN `struct can_frame` -> message (error class in `arbitration_id`)."""
    if len(buf) < _HEADER.size:
        raise ValueError(f"truncated SocketCAN frame ({len(buf)} bytes)")
    can_id, length = _HEADER.unpack_from(buf)
    if length > 8:
        raise ValueError(f"SocketCAN frame with len {length} > 8 (CAN FD is not supported)")
    err = bool(can_id & CAN_ERR_FLAG)
    rtr = bool(can_id & CAN_RTR_FLAG) and not err
    ext = bool(can_id & CAN_EFF_FLAG)
    data = b"" if rtr else bytes(buf[8:8 + length])
    if len(data) < (0 if rtr else length):
        raise ValueError("truncated SocketCAN frame data")
    return NsMessage(
        timestamp=timestamp_ns / _NS,
        timestamp_ns=timestamp_ns,
        arbitration_id=can_id & (CAN_ERR_MASK if err else CAN_EFF_MASK if ext else CAN_SFF_MASK),
        is_extended_id=ext,
        is_remote_frame=rtr,
        is_error_frame=err,
        dlc=length,
        data=data,
        channel=channel,
        check=False,
    )


class PcapWriter(BinaryIOMessageWriter):
    """python-can writer for `.pcap` (LINKTYPE_CAN_SOCKETCAN, nanosecond timestamps).

    Uses `msg.timestamp_ns` when the message has it (the emulator's exact time), else the
    float `timestamp`.
    """

    def __init__(self, file: StringPathLike | BinaryIO, **kwargs: Any) -> None:
        if kwargs.get("append", False):
            raise ValueError("PcapWriter cannot append to an existing file")
        super().__init__(file, mode="wb")
        self._pcap = dpkt.pcap.Writer(self.file, snaplen=CAN_MTU,
                                      linktype=LINKTYPE_CAN_SOCKETCAN, nano=True)

    def on_message_received(self, msg: can.Message) -> None:
        # dpkt splits the timestamp with int() and % 1; a Decimal keeps every nanosecond,
        # where a float near 1.7e9 s would keep only ~0.2 µs.
        ts = Decimal(message_ns(msg)).scaleb(-9)
        self._pcap.writepkt_time(pack_frame(msg), ts)

    def stop(self) -> None:
        if not self.file.closed:
            self.file.flush()
        super().stop()


class PcapReader(BinaryIOMessageReader):
    """python-can reader for `.pcap` files of LINKTYPE_CAN_SOCKETCAN (µs or ns magic).

    Yields `NsMessage` objects: `timestamp` float seconds, `timestamp_ns` exact.
    """

    def __init__(self, file: StringPathLike | BinaryIO, channel: Any = None,
                 **kwargs: Any) -> None:
        super().__init__(file, mode="rb")
        self.channel = channel
        try:
            self._pcap = dpkt.pcap.Reader(self.file)
        except (ValueError, dpkt.Error) as exc:
            self.file.close()
            raise ValueError(f"not a pcap file ({exc})") from None
        if self._pcap.datalink() != LINKTYPE_CAN_SOCKETCAN:
            self.file.close()
            raise ValueError(f"pcap link type {self._pcap.datalink()} is not SocketCAN "
                             f"({LINKTYPE_CAN_SOCKETCAN})")

    def __iter__(self) -> Iterator[NsMessage]:
        for ts, buf in self._pcap:
            yield unpack_frame(buf, seconds_to_ns(ts), self.channel)
        self.stop()


# python-can finds these through the entry points in pyproject.toml once the package is
# installed; registering them here as well makes a plain checkout (PYTHONPATH=.) behave the
# same, so `can.Logger("x.pcap")` and `can.LogReader("x.pcap")` work wherever this is imported.
can.io.logger.MESSAGE_WRITERS.setdefault(".pcap", PcapWriter)
can.io.player.MESSAGE_READERS.setdefault(".pcap", PcapReader)
