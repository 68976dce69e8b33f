"""The one rule for a bus bitrate: classic CAN, and a whole number of nanoseconds per bit."""

from __future__ import annotations

from emulator.clock import NS_PER_S

MIN_BITRATE = 10_000  # ISO 11898-1 classic CAN: 10 kbit/s ..
MAX_BITRATE = 1_000_000  # .. 1 Mbit/s


def bit_time_ns(bitrate: object) -> int:
    """Nanoseconds per bit of ``bitrate`` (bit/s); ValueError naming the value if the rate is
    not classic CAN (10 k..1 M) or 1e9/bitrate is not an exact integer."""
    if isinstance(bitrate, bool) or not isinstance(bitrate, int):
        raise ValueError(f"bitrate {bitrate!r}: must be an integer number of bit/s")
    if not MIN_BITRATE <= bitrate <= MAX_BITRATE:
        raise ValueError(f"bitrate {bitrate}: must be {MIN_BITRATE} .. {MAX_BITRATE} bit/s "
                         "(classic CAN)")
    if NS_PER_S % bitrate:
        raise ValueError(f"bitrate {bitrate}: 1e9/bitrate ns per bit must be an exact integer "
                         "(e.g. 125000, 250000, 500000, 800000, 1000000)")
    return NS_PER_S // bitrate
