"""Frame lengths against an independent computation on '0'/'1' strings."""

from __future__ import annotations

import numpy as np
import pytest

from emulator.can import Frame, ack_slot_index, crc15, eof_bits, frame_bits, stuffed_len
from emulator.can.frame import arbitration_key, field_at

# --- reference model: strings, long division, scanning (deliberately not the production route)

GENERATOR = "1100010110011001"  # x^15+x^14+x^10+x^8+x^7+x^4+x^3+1


def ref_crc(bits: str) -> str:
    """CRC-15 as the remainder of bits * x^15 divided by the generator (mod 2)."""
    work = list(bits + "0" * 15)
    for i in range(len(bits)):
        if work[i] == "1":
            for j, g in enumerate(GENERATOR):
                work[i + j] = "0" if work[i + j] == g else "1"
    return "".join(work[-15:])


def ref_unstuffed(can_id: int, ext: bool, rtr: bool, dlc: int, data: bytes) -> str:
    r = "1" if rtr else "0"
    if ext:
        ident = format(can_id, "029b")
        s = "0" + ident[:11] + "1" + "1" + ident[11:] + r + "0" + "0"
    else:
        s = "0" + format(can_id, "011b") + r + "0" + "0"
    s += format(dlc, "04b")
    if not rtr:
        s += "".join(format(b, "08b") for b in data)
    return s + ref_crc(s)


def ref_stuff(bits: str) -> str:
    out: list[str] = []
    last, run = "", 0
    for ch in bits:
        out.append(ch)
        run = run + 1 if ch == last else 1
        last = ch
        if run == 5:
            comp = "1" if ch == "0" else "0"
            out.append(comp)
            last, run = comp, 1
    return "".join(out)


def ref_frame_bits(can_id: int, ext: bool, rtr: bool, dlc: int, data: bytes) -> int:
    stuffed = ref_stuff(ref_unstuffed(can_id, ext, rtr, dlc, data))
    # CRC delimiter, ACK slot, ACK delimiter, 7 EOF, 3 intermission
    return len(stuffed) + 1 + 1 + 1 + 7 + 3


def bounds(ext: bool, n: int) -> tuple[int, int]:
    """Published min/max lengths incl. 3-bit IFS (Davis et al., 2007, worst-case stuffing)."""
    if ext:
        return 8 * n + 67, 8 * n + 67 + (54 + 8 * n - 1) // 4
    return 8 * n + 47, 8 * n + 47 + (34 + 8 * n - 1) // 4


# --- tests ------------------------------------------------------------------------------------


def test_crc15_check_value() -> None:
    # Catalogued CRC-15/CAN check value over ASCII "123456789".
    msg = b"123456789"
    assert crc15(int.from_bytes(msg, "big"), 8 * len(msg)) == 0x059E
    bits = "".join(format(b, "08b") for b in msg)
    assert int(ref_crc(bits), 2) == 0x059E


def test_reference_stuffing_rule() -> None:
    # Stuff bits count toward the following run.
    assert ref_stuff("000001111") == "00000111110"
    assert ref_stuff("0000") == "0000"


def random_frames(seed: int, count: int) -> list[Frame]:
    rng = np.random.default_rng(seed)
    frames = []
    for _ in range(count):
        ext = bool(rng.integers(2))
        rtr = rng.random() < 0.2
        dlc = int(rng.integers(0, 9))
        can_id = int(rng.integers(0, 1 << (29 if ext else 11)))
        if rtr:
            frames.append(Frame(can_id, b"", extended=ext, rtr=True, dlc=dlc))
        else:
            frames.append(Frame(can_id, rng.bytes(dlc), extended=ext))
    return frames


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_random_frames_match_reference(seed: int) -> None:
    for f in random_frames(seed, 1500):
        expect = ref_frame_bits(f.can_id, f.extended, f.rtr, f.dlc, f.data)
        assert frame_bits(f) == expect, f
        assert eof_bits(f) == expect - 3
        assert ack_slot_index(f) == len(ref_stuff(ref_unstuffed(
            f.can_id, f.extended, f.rtr, f.dlc, f.data))) + 1
        lo, hi = bounds(f.extended, 0 if f.rtr else f.dlc)
        assert lo <= frame_bits(f) <= hi


CORNERS = [
    Frame(0, bytes(8)),  # all dominant: id 0 and zero data, long runs everywhere
    Frame(0, b""),
    Frame(0x7FF, b"\xff" * 8),  # all recessive id and data
    Frame(0x7FF, b"", rtr=True, dlc=8),
    Frame(0, bytes(8), extended=True),
    Frame(0x1FFFFFFF, b"\xff" * 8, extended=True),
    Frame(0x555, b"\x55" * 8),  # alternating: no stuffing in id/data
    Frame(0x2AA, b"\xaa" * 8),
    Frame(0x0F0, b"\x0f\x0f\x0f\x0f\x0f\x0f\x0f\x0f"),
]


@pytest.mark.parametrize("frame", CORNERS, ids=lambda f: f"{f.can_id:x}-{f.data.hex()}-{f.rtr}")
def test_corner_cases(frame: Frame) -> None:
    expect = ref_frame_bits(frame.can_id, frame.extended, frame.rtr, frame.dlc, frame.data)
    assert frame_bits(frame) == expect
    lo, hi = bounds(frame.extended, 0 if frame.rtr else frame.dlc)
    assert lo <= expect <= hi


def test_published_bounds_8_byte_frames() -> None:
    assert bounds(False, 8) == (111, 135)
    assert bounds(True, 8) == (131, 160)
    # Alternating bits stuff nothing in id/data; the zero frame stuffs heavily.
    unstuffed = len(ref_unstuffed(0, False, False, 8, bytes(8)))
    assert unstuffed + 13 == 111
    zero = frame_bits(Frame(0, bytes(8)))
    assert zero - 111 == len(ref_stuff(ref_unstuffed(0, False, False, 8, bytes(8)))) - unstuffed
    assert zero > 111 + 15  # a 15-bit run at the start plus 64 zero data bits
    assert frame_bits(Frame(0x555, b"\x55" * 8)) - 111 <= 3  # stuffing only in the CRC


def test_known_zero_frame_length() -> None:
    # Hand count: SOF + id 0 + RTR/IDE/r0 = 15 dominant bits, DLC 1000, 64 dominant data bits.
    s = ref_unstuffed(0, False, False, 8, bytes(8))
    assert s.startswith("0" * 15 + "1000" + "0" * 64)
    assert frame_bits(Frame(0, bytes(8))) == len(ref_stuff(s)) + 13


def test_frame_validation() -> None:
    with pytest.raises(ValueError):
        Frame(0x800, b"")
    with pytest.raises(ValueError):
        Frame(1 << 29, b"", extended=True)
    with pytest.raises(ValueError):
        Frame(1, bytes(9))
    with pytest.raises(ValueError):
        Frame(1, b"\x01", rtr=True)
    with pytest.raises(ValueError):
        Frame(1, b"\x01\x02", dlc=3)
    assert Frame(1, bytearray(b"\x01")).data == b"\x01"
    assert Frame(1, b"\x01\x02").dlc == 2
    assert Frame(1, rtr=True, dlc=4).dlc == 4


def test_arbitration_key_is_wire_order() -> None:
    def ref_arb(f: Frame) -> str:
        # Arbitration bits as on the wire, up to and including IDE / RTR of the frame.
        s = ref_unstuffed(f.can_id, f.extended, f.rtr, f.dlc, f.data)
        return s[1:33] if f.extended else s[1:14]

    frames = random_frames(7, 300) + [Frame(0x100, b""), Frame(0x100, rtr=True),
                                      Frame(0x100 << 18, b"", extended=True),
                                      Frame((0x100 << 18) | 5, rtr=True, extended=True)]
    for a in frames:
        for b in frames[:60]:
            ra, rb = ref_arb(a), ref_arb(b)
            n = min(len(ra), len(rb))
            if ra[:n] != rb[:n]:
                assert (arbitration_key(a) < arbitration_key(b)) == (ra[:n] < rb[:n])


def test_stuffed_len_and_field_names() -> None:
    f = Frame(0x123, b"\x01\x02\x03")
    n = stuffed_len(f)
    assert field_at(f, 0) == "SOF"
    assert field_at(f, 1) == "ID28_21"
    assert field_at(f, n - 1) == "CRC_SEQ"
    assert field_at(f, n) == "CRC_DEL"
    assert field_at(f, n + 1) == "ACK"
    assert field_at(f, n + 2) == "ACK_DEL"
    assert field_at(f, n + 3) == "EOF"
    assert field_at(f, 25) == "DATA"
