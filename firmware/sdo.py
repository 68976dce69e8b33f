"""CANopen SDO server (CiA 301): expedited and segmented upload and download.

One per node, serving the node's `firmware.objdict.NodeDictionary`.  Requests arrive on
0x600+node and are answered on 0x580+node from the board's frame handler, so a response is
queued the instant its request is received.  Block transfer is not implemented and answered
with abort 0x05040001 (command specifier not valid), as CiA 301 allows.

Values live in `values` keyed by (index, sub): the firmware's CANopen layer updates the
dynamic ones (error register, error history, PDO images) and `on_write` lets it act on a write
(a new heartbeat time takes effect at once).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from firmware import objdict as od

SDO_RX_BASE = 0x600  # client -> server
SDO_TX_BASE = 0x580  # server -> client

# Abort codes (CiA 301 table 22).
ABORT_TOGGLE = 0x0503_0000
ABORT_COMMAND = 0x0504_0001
ABORT_UNSUPPORTED = 0x0601_0000
ABORT_READ_ONLY = 0x0601_0002
ABORT_NO_OBJECT = 0x0602_0000
ABORT_LENGTH = 0x0607_0010
ABORT_TOO_LONG = 0x0607_0012
ABORT_TOO_SHORT = 0x0607_0013
ABORT_NO_SUBINDEX = 0x0609_0011
ABORT_VALUE = 0x0609_0030
ABORT_GENERAL = 0x0800_0000

WriteHook = Callable[[int, int, int | str], int | None]  # (index, sub, value) -> abort or None


def encode(var: od.OdVar, value: int | str) -> bytes:
    """The SDO bytes of ``value`` for entry ``var`` (little-endian, strings as ASCII)."""
    if isinstance(value, str):
        return value.encode("ascii")
    size = var.size or 4
    signed = var.dtype in od.SIGNED_TYPES
    return int(value).to_bytes(size, "little", signed=signed)


def decode(var: od.OdVar, data: bytes) -> int | str:
    if var.dtype == od.VISIBLE_STRING:
        return data.decode("ascii", "replace")
    return int.from_bytes(data, "little", signed=var.dtype in od.SIGNED_TYPES)


def _abort(index: int, sub: int, code: int) -> bytes:
    return bytes((0x80, index & 0xFF, index >> 8, sub)) + code.to_bytes(4, "little")


class SdoServer:
    """The SDO server of one node.  `handle(data)` returns the response payload (or None)."""

    def __init__(self, dictionary: od.NodeDictionary, on_write: WriteHook | None = None) -> None:
        self.dictionary = dictionary
        self.node_id = dictionary.node_id
        self.rx_id = SDO_RX_BASE + dictionary.node_id
        self.tx_id = SDO_TX_BASE + dictionary.node_id
        self.on_write = on_write
        self.values: dict[tuple[int, int], int | str] = {}
        # PDO images: CAN id -> ((index, sub) per codec output, in signal order)
        self._images: dict[int, tuple[Any, tuple[tuple[int, int], ...]]] = {}
        for p in dictionary.pdos:
            order = sorted(p.message.signals, key=lambda s: s.start)
            keys = tuple((p.image_index, order.index(s) + 1) for s in p.message.signals)
            self._images[p.message.frame_id] = (p.message.codec, keys)
        self._latest: dict[int, bytes] = {}  # CAN id -> last PDO data, not yet in `values`
        self.reset(0x0000, 0xFFFF)
        self._transfer: tuple[Any, ...] | None = None
        self.requests = 0
        self.aborts = 0

    def reset(self, first: int, last: int) -> None:
        """Power-on values for indices first..last (Reset Communication: 0x1000..0x1FFF)."""
        self._decode_images()  # a PDO seen before the reset is overwritten by it, as it was
        for o in self.dictionary.objects:
            if first <= o.index <= last:
                for v in o.subs:
                    self.values[(v.index, v.sub)] = v.value
        self._transfer = None

    def pdo_image(self, can_id: int, data: bytes) -> None:
        """Record the contents of a PDO sent or received (its image record).

        The frame is kept as it came and decoded into `values` when something reads them (an
        SDO request, a reset): a node sends and receives a PDO every SYNC and is asked for its
        image rarely, so only the last frame of each PDO is ever decoded.
        """
        if can_id in self._images:
            self._latest[can_id] = bytes(data)

    def _decode_images(self) -> None:
        """Bring the PDO image records in `values` up to the last frame of each PDO."""
        latest = self._latest
        if latest:
            values = self.values
            for can_id, data in latest.items():
                codec, keys = self._images[can_id]
                for key, raw in zip(keys, codec.unpack(data), strict=True):
                    values[key] = raw
            latest.clear()

    # -- protocol ----------------------------------------------------------------------------
    def handle(self, data: bytes) -> bytes | None:
        """One request (8 bytes) -> the response payload; None for a client's abort."""
        self.requests += 1
        self._decode_images()
        if len(data) != 8:
            return None  # CiA 301: an SDO frame is always 8 bytes; ignore the malformed one
        ccs = data[0] >> 5
        index = data[1] | (data[2] << 8)
        sub = data[3]
        if ccs == 4:  # abort from the client
            self._transfer = None
            return None
        if ccs == 1:
            return self._initiate_download(data, index, sub)
        if ccs == 0:
            return self._download_segment(data)
        if ccs == 2:
            return self._initiate_upload(index, sub)
        if ccs == 3:
            return self._upload_segment(data)
        self._transfer = None
        return self._fail(index, sub, ABORT_COMMAND)

    def _fail(self, index: int, sub: int, code: int) -> bytes:
        self.aborts += 1
        self._transfer = None
        return _abort(index, sub, code)

    def _lookup(self, index: int, sub: int) -> tuple[od.OdVar | None, int]:
        var = self.dictionary.var(index, sub)
        if var is not None:
            return var, 0
        return None, ABORT_NO_SUBINDEX if self.dictionary.has_index(index) else ABORT_NO_OBJECT

    def _initiate_upload(self, index: int, sub: int) -> bytes:
        var, err = self._lookup(index, sub)
        if var is None:
            return self._fail(index, sub, err)
        payload = encode(var, self.values[(index, sub)])
        head = bytes((index & 0xFF, index >> 8, sub))
        if len(payload) <= 4:
            self._transfer = None
            n = 4 - len(payload)
            return bytes((0x43 | (n << 2),)) + head + payload.ljust(4, b"\0")
        self._transfer = ("up", index, sub, payload, 0, 0)
        return bytes((0x41,)) + head + len(payload).to_bytes(4, "little")

    def _upload_segment(self, data: bytes) -> bytes:
        t = self._transfer
        toggle = (data[0] >> 4) & 1
        if t is None or t[0] != "up":
            return self._fail(0, 0, ABORT_COMMAND)
        _, index, sub, payload, offset, want = t
        if toggle != want:
            return self._fail(index, sub, ABORT_TOGGLE)
        chunk = payload[offset:offset + 7]
        offset += len(chunk)
        last = offset >= len(payload)
        self._transfer = None if last else ("up", index, sub, payload, offset, want ^ 1)
        return bytes(((toggle << 4) | ((7 - len(chunk)) << 1) | int(last),)) + chunk.ljust(7,
                                                                                            b"\0")

    def _initiate_download(self, data: bytes, index: int, sub: int) -> bytes:
        var, err = self._lookup(index, sub)
        if var is None:
            return self._fail(index, sub, err)
        if var.access != "rw":
            return self._fail(index, sub, ABORT_READ_ONLY)
        expedited, sized = data[0] & 0x02, data[0] & 0x01
        if expedited:
            n = 4 - ((data[0] >> 2) & 3) if sized else (var.size or 4)
            return self._store(var, bytes(data[4:4 + n]))
        size = int.from_bytes(data[4:8], "little") if sized else -1
        self._transfer = ("down", var, size, b"", 0)
        return bytes((0x60, index & 0xFF, index >> 8, sub, 0, 0, 0, 0))

    def _download_segment(self, data: bytes) -> bytes:
        t = self._transfer
        toggle = (data[0] >> 4) & 1
        if t is None or t[0] != "down":
            return self._fail(0, 0, ABORT_COMMAND)
        _, var, size, buf, want = t
        if toggle != want:
            return self._fail(var.index, var.sub, ABORT_TOGGLE)
        n = 7 - ((data[0] >> 1) & 7)
        buf += bytes(data[1:1 + n])
        if data[0] & 1:  # last segment
            if size >= 0 and len(buf) != size:
                return self._fail(var.index, var.sub, ABORT_LENGTH)
            resp = self._store(var, buf)
            if resp[0] == 0x80:
                return resp
        else:
            self._transfer = ("down", var, size, buf, want ^ 1)
        return bytes(((0x20 | (toggle << 4)),)) + bytes(7)

    def _store(self, var: od.OdVar, payload: bytes) -> bytes:
        """Check the size, run the write hook, keep the value; the download response."""
        size = var.size
        if size is not None and len(payload) != size:
            code = ABORT_TOO_LONG if len(payload) > size else ABORT_TOO_SHORT
            return self._fail(var.index, var.sub, code)
        value = decode(var, payload)
        if self.on_write is not None:
            err = self.on_write(var.index, var.sub, value)
            if err:
                return self._fail(var.index, var.sub, err)
        self.values[(var.index, var.sub)] = value
        self._transfer = None
        return bytes((0x60, var.index & 0xFF, var.index >> 8, var.sub, 0, 0, 0, 0))
