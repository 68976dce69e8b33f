"""Classic CAN 2.0A/2.0B data and remote frames and their exact length on the wire.

Layout of a frame, bit 0 = SOF (ISO 11898-1, classic format):

    base (2.0A):     SOF | ID[10:0] | RTR | IDE=0 | r0 | DLC[3:0] | DATA | CRC[14:0]
    extended (2.0B): SOF | ID[28:18] | SRR=1 | IDE=1 | ID[17:0] | RTR | r1 | r0 | DLC | DATA | CRC
    then, never stuffed: CRC delimiter | ACK slot | ACK delimiter | EOF x7 | intermission x3

The CRC-15 (polynomial 0x4599, initial value 0) covers the unstuffed bits SOF..DATA.  Stuffing
covers SOF..CRC: after five equal bits the complement is inserted, and the inserted bit counts
toward the next run (so ``00000 1111`` becomes ``00000 1 1111 0``).

The bus asks for a frame's length once per frame: the state after the header (SOF..DLC) is
cached per header, the data bytes and the CRC run on Python ints and byte-wide tables (CRC,
stuffing) rather than bit by bit.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Final

CRC15_POLY = 0x4599
"""x^15 + x^14 + x^10 + x^8 + x^7 + x^4 + x^3 + 1, without the x^15 term."""

STD_ID_MAX: Final = 0x7FF
EXT_ID_MAX: Final = 0x1FFFFFFF

# Fixed-form tail after the CRC sequence: CRC delimiter, ACK slot, ACK delimiter, 7 EOF bits.
_TAIL_TO_EOF = 1 + 1 + 1 + 7
INTERMISSION_BITS = 3


_setattr: Final = object.__setattr__  # read once (compiled, `object.__setattr__` is two lookups)


@dataclass(frozen=True, slots=True, init=False)
class Frame:
    """A classic CAN frame as the application sees it.

    ``dlc`` is derived from ``data`` for data frames; for remote frames (``rtr=True``) ``data``
    must be empty and ``dlc`` is the requested length (0..8).  ``data`` may be given as a
    bytearray or a list of ints; the frame stores immutable bytes (a hashable key).
    """

    can_id: int
    data: bytes
    extended: bool
    rtr: bool
    dlc: int

    def __init__(self, can_id: int, data: bytes | bytearray | Iterable[int] = b"",
                 extended: bool = False, rtr: bool = False, dlc: int = -1) -> None:
        limit = EXT_ID_MAX if extended else STD_ID_MAX
        if not 0 <= can_id <= limit:
            raise ValueError(f"CAN id {can_id:#x} out of range for "
                             f"{'29' if extended else '11'}-bit identifiers")
        if not isinstance(data, bytes):
            data = bytes(data)
        if rtr:
            if data:
                raise ValueError("a remote frame carries no data")
            n = 0 if dlc < 0 else dlc
        else:
            if dlc not in (-1, len(data)):
                raise ValueError(f"dlc {dlc} does not match {len(data)} data bytes")
            n = len(data)
        if not 0 <= n <= 8:
            raise ValueError(f"classic CAN carries 0..8 bytes, got dlc {n}")
        # frozen: the dataclass's own __setattr__ refuses assignment
        set_ = _setattr
        set_(self, "can_id", can_id)
        set_(self, "data", data)
        set_(self, "extended", extended)
        set_(self, "rtr", rtr)
        set_(self, "dlc", n)


def _crc15_table() -> tuple[int, ...]:
    """Byte-at-a-time table for CRC-15 (MSB first)."""
    table = []
    for byte in range(256):
        reg = byte << 7
        for _ in range(8):
            reg = ((reg << 1) ^ CRC15_POLY) if reg & 0x4000 else (reg << 1)
            reg &= 0x7FFF
        table.append(reg)
    return tuple(table)


_CRC_TABLE: Final = _crc15_table()


def crc15(value: int, nbits: int) -> int:
    """CRC-15/CAN of the ``nbits`` low bits of ``value``, most significant bit first."""
    crc = 0
    lead = nbits % 8
    # The header is not byte aligned: feed the leading bits one at a time, then whole bytes.
    for i in range(nbits - 1, nbits - 1 - lead, -1):
        fb = ((value >> i) & 1) ^ (crc >> 14)
        crc = ((crc << 1) & 0x7FFF) ^ (CRC15_POLY if fb else 0)
    for shift in range(nbits - lead - 8, -1, -8):
        byte = (value >> shift) & 0xFF
        crc = ((crc << 8) & 0x7FFF) ^ _CRC_TABLE[((crc >> 7) ^ byte) & 0xFF]
    return crc


def unstuffed_bits(can_id: int, extended: bool, rtr: bool, dlc: int,
                   data: bytes) -> tuple[int, int]:
    """The bits SOF..CRC before stuffing, as ``(value, nbits)`` with SOF as the top bit."""
    if extended:
        # SOF=0, base id, SRR=1, IDE=1, id extension, RTR, r1=0, r0=0
        v = can_id >> 18
        v = (v << 2) | 0b11
        v = (v << 18) | (can_id & 0x3FFFF)
        v = (v << 3) | (int(rtr) << 2)
        n = 1 + 11 + 2 + 18 + 3
    else:
        # SOF=0, id, RTR, IDE=0, r0=0
        v = (can_id << 3) | (int(rtr) << 2)
        n = 1 + 11 + 3
    v = (v << 4) | dlc
    n += 4
    if not rtr and data:
        v = (v << (8 * len(data))) | int.from_bytes(data, "big")
        n += 8 * len(data)
    v = (v << 15) | crc15(v, n)
    return v, n + 15


# Bit stuffing as a finite-state machine over the unstuffed stream.  State 0: no bit yet;
# state 1 + 4 * b + (k - 1): the last k (1..4) wire bits equal b.  After five equal bits the
# complement is inserted and counts as the first bit of the next run (state of 1 - b, k = 1).
def _stuff_bit(state: int, b: int) -> tuple[int, int]:
    """One input bit: (next state, stuff bits inserted after it)."""
    if state:
        prev, k = (state - 1) >> 2, ((state - 1) & 3) + 1
        if b == prev:
            if k == 4:
                return 1 + 4 * (1 - b), 1  # the fifth equal bit: stuff its complement
            return state + 1, 0
    return 1 + 4 * b, 0


def _stuff_table(width: int) -> tuple[int, ...]:
    """Per (state, `width` bits): next state * 16 + stuff bits, at index state << width | bits."""
    out = []
    for state in range(9):
        for bits in range(1 << width):
            st, n = state, 0
            for k in range(width - 1, -1, -1):
                st, d = _stuff_bit(st, (bits >> k) & 1)
                n += d
            out.append(st * 16 + n)
    for _ in range(9, 16):  # unused states: pad so that index = state << width | bits
        out.extend([0] * (1 << width))
    return tuple(out)


_STUFF_BYTE: Final = _stuff_table(8)
_STUFF_BIT: Final = _stuff_table(1)
_STUFF_7: Final = _stuff_table(7)  # the top 7 of the 15 CRC bits


def count_stuff_bits(value: int, nbits: int) -> int:
    """Stuff bits the transmitter inserts into the ``nbits``-bit stream ``value``.

    After five equal bits the complement is inserted, and the inserted bit counts toward the
    next run (so ``00000 1111`` becomes ``00000 1 1111 0``); a fifth equal bit at the very end
    of the stream is stuffed too.  Table-driven: the leading ``nbits % 8`` bits one at a time,
    then whole bytes (`_stuff_table`).
    """
    st = stuff = 0
    lead = nbits % 8
    by_bit = _STUFF_BIT
    for i in range(nbits - 1, nbits - 1 - lead, -1):
        e = by_bit[(st << 1) | ((value >> i) & 1)]
        st = e >> 4
        stuff += e & 15
    by_byte = _STUFF_BYTE
    for shift in range(nbits - lead - 8, -1, -8):
        e = by_byte[(st << 8) | ((value >> shift) & 0xFF)]
        st = e >> 4
        stuff += e & 15
    return stuff


def _header_state(can_id: int, extended: bool, rtr: bool, dlc: int) -> tuple[int, int, int, int]:
    """CRC register, stuffing state, stuff bits so far and bit count after SOF..DLC."""
    value, n = unstuffed_bits(can_id, extended, rtr, dlc, b"")
    value >>= 15  # drop the CRC: only the header bits
    n -= 15
    crc = 0
    st = stuff = 0
    for i in range(n - 1, -1, -1):
        b = (value >> i) & 1
        fb = b ^ (crc >> 14)
        crc = ((crc << 1) & 0x7FFF) ^ (CRC15_POLY if fb else 0)
        e = _STUFF_BIT[(st << 1) | b]
        st = e >> 4
        stuff += e & 15
    return crc, st, stuff, n


# `_header_state` by header, keyed by one int (id, IDE, RTR, DLC): a bus has a few dozen
# headers, so the cache stays small; cleared if a babbler's random ids ever fill it.
_HEADERS: Final[dict[int, tuple[int, int, int, int]]] = {}
_HEADERS_MAX: Final = 1 << 12


def clear_caches() -> None:
    """Forget the cached header states (a benchmark run pays for its frames, as a fresh run
    does)."""
    _HEADERS.clear()


def _stuffed_len(can_id: int, extended: bool, rtr: bool, dlc: int, data: bytes) -> int:
    # Same result as  value, n = unstuffed_bits(...); n + count_stuff_bits(value, n),  but the
    # CRC and the stuffing state machine run together over the data bytes, from the cached
    # state after the header, and then over the 15 CRC bits.  Not cached itself: PDO payloads
    # rarely recur, and the few table steps cost less than a cache lookup keyed by the frame.
    key = (can_id << 6) | (32 if extended else 0) | (16 if rtr else 0) | dlc
    header = _HEADERS.get(key)
    if header is None:
        if len(_HEADERS) >= _HEADERS_MAX:
            _HEADERS.clear()
        header = _HEADERS[key] = _header_state(can_id, extended, rtr, dlc)
    crc, st, stuff, n = header
    if not rtr and data:
        crc_t, by_byte = _CRC_TABLE, _STUFF_BYTE
        for byte in data:
            crc = ((crc << 8) & 0x7FFF) ^ crc_t[((crc >> 7) ^ byte) & 0xFF]
            e = by_byte[(st << 8) | byte]
            st = e >> 4
            stuff += e & 15
        n += 8 * len(data)
    e = _STUFF_7[(st << 7) | (crc >> 8)]
    stuff += (e & 15) + (_STUFF_BYTE[((e >> 4) << 8) | (crc & 0xFF)] & 15)
    return n + 15 + stuff


def stuffed_len(frame: Frame) -> int:
    """Bits SOF..end of CRC sequence on the wire, stuff bits included."""
    return _stuffed_len(frame.can_id, frame.extended, frame.rtr, frame.dlc, frame.data)


def eof_bits(frame: Frame) -> int:
    """Bits from SOF to the end of EOF (the instant receivers get the frame)."""
    return _stuffed_len(frame.can_id, frame.extended, frame.rtr, frame.dlc,
                        frame.data) + _TAIL_TO_EOF


def frame_bits(frame: Frame) -> int:
    """Bits the frame occupies the bus, SOF to the end of the 3-bit intermission."""
    return _stuffed_len(frame.can_id, frame.extended, frame.rtr, frame.dlc,
                        frame.data) + _TAIL_TO_EOF + INTERMISSION_BITS


def ack_slot_index(frame: Frame) -> int:
    """Bit index (SOF = 0) of the ACK slot."""
    return stuffed_len(frame) + 1


def arbitration_key(frame: Frame) -> int:
    """The arbitration bits as an int; the numerically smaller key wins (dominant = 0).

    Base:     ID[10:0] RTR IDE=0 (then padding)
    Extended: ID[28:18] SRR=1 IDE=1 ID[17:0] RTR
    A base frame beats an extended one with the same top 11 bits (its RTR or IDE is dominant
    where the extended frame sends SRR/IDE recessive); a data frame beats a remote frame.
    """
    if frame.extended:
        i = frame.can_id
        return ((i >> 18) << 21) | (0b11 << 19) | ((i & 0x3FFFF) << 1) | int(frame.rtr)
    return (frame.can_id << 21) | (int(frame.rtr) << 20)


# --- field map, used only on the (rare) error path to say where an error hit -----------------

def field_layout(frame: Frame) -> list[tuple[str, int]]:
    """Unstuffed fields SOF..CRC as ``(name, width)`` in wire order."""
    fields: list[tuple[str, int]] = [("SOF", 1)]
    if frame.extended:
        fields += [("ID28_21", 8), ("ID20_18", 3), ("SRTR", 1), ("IDE", 1), ("ID17_13", 5),
                   ("ID12_05", 8), ("ID04_00", 5), ("RTR", 1), ("RES1", 1), ("RES0", 1)]
    else:
        # error.h names a base frame's RTR bit SRTR ("substitute RTR (SFF: RTR)"); RTR (0x0C)
        # is the extended frame's.
        fields += [("ID28_21", 8), ("ID20_18", 3), ("SRTR", 1), ("IDE", 1), ("RES0", 1)]
    fields.append(("DLC", 4))
    if not frame.rtr and frame.dlc:
        fields.append(("DATA", 8 * frame.dlc))
    fields.append(("CRC_SEQ", 15))
    return fields


def field_at(frame: Frame, bit: int) -> str:
    """Name of the field that stuffed bit index ``bit`` (SOF = 0) belongs to.

    Stuff bits belong to the field of the bit before them.  Names follow the SocketCAN
    location names (``linux/can/error.h``: CAN_ERR_PROT_LOC_*).
    """
    value, n = unstuffed_bits(frame.can_id, frame.extended, frame.rtr, frame.dlc, frame.data)
    # Walk the stream bit by bit, tracking where each wire bit came from.
    owner: list[int] = []
    prev, count = -1, 0
    for i in range(n - 1, -1, -1):
        b = (value >> i) & 1
        count = count + 1 if b == prev else 1
        prev = b
        owner.append(n - 1 - i)
        if count == 5:
            owner.append(n - 1 - i)  # the stuff bit
            prev, count = 1 - b, 1
    if bit < len(owner):
        src = owner[bit]
        pos = 0
        for name, width in field_layout(frame):
            if src < pos + width:
                return name
            pos += width
    tail = bit - len(owner)
    if tail == 0:
        return "CRC_DEL"
    if tail == 1:
        return "ACK"
    if tail == 2:
        return "ACK_DEL"
    if tail < 10:
        return "EOF"
    return "INTERM"
