"""Register arithmetic shared by the firmware."""

from __future__ import annotations


def wrap_delta32(new: int, old: int) -> int:
    """Signed difference `new - old` of two readings of a wrapping 32-bit counter."""
    return ((new - old + 0x8000_0000) & 0xFFFF_FFFF) - 0x8000_0000
