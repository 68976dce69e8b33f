"""Reading, filtering, decoding and measuring CAN traces in any python-can format.

Reading is python-can's `can.LogReader` (format by extension, `.pcap` through our plugin);
filters use candump's syntax and SocketCAN's match rule; decoding uses the DBC exported from
the CAN matrix; statistics measure bus load from each frame's exact bit length
(`emulator.can.frame.frame_bits`).
"""

from __future__ import annotations

import math
import re
import statistics
from collections.abc import Callable, Generator, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

import can
from can.io.canutils import CanutilsLogReader

from firmware.canmatrix import SYNC_ID
from harness.errors import UsageError
from harness.pcap import (
    CAN_EFF_FLAG,
    CAN_EFF_MASK,
    CAN_ERR_MASK,
    CAN_RTR_FLAG,
    CAN_SFF_MASK,
    message_ns,
)

READABLE = (".asc", ".blf", ".csv", ".db", ".log", ".mf4", ".pcap", ".trc")

# ---------------------------------------------------------------------------------- reading


def read_trace(path: str | Path) -> Iterator[can.Message]:
    """Every message of the trace at `path`, in file order.

    The file is opened here (bad path or format raise at once, before an output is created);
    parse failures while iterating raise too.  Any failure is a `UsageError` naming the file
    and the reason: a trace is user input, and python-can's readers raise whatever their
    parser meets (ValueError, IndexError, struct.error, UnicodeDecodeError ...).
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in READABLE and suffix != ".gz":
        raise UsageError(f"unknown trace format {suffix or '(no extension)'!r} for {path}; "
                         f"readable: {' '.join(READABLE)}")
    if path.is_dir():
        raise UsageError(f"cannot read {path}: it is a directory")
    if not path.is_file():
        raise UsageError(f"cannot read {path}: no such file")
    try:
        reader = _open_reader(path, suffix)
    except OSError as exc:
        raise UsageError(f"cannot read {path}: {exc.strerror or exc}") from None
    except Exception as exc:  # noqa: BLE001 - any parser failure is bad input, see docstring
        raise UsageError(f"cannot read {path}: not a valid {suffix} trace ({_reason(exc)})") \
            from None
    return _iterate(reader, path, suffix)


def _iterate(reader: can.io.generic.MessageReader, path: Path,
             suffix: str) -> Iterator[can.Message]:
    n = 0
    try:
        for msg in reader:
            n += 1
            yield msg
    except Exception as exc:  # noqa: BLE001 - as in read_trace
        raise UsageError(f"{path}: corrupt {suffix} trace after {n} frames ({_reason(exc)})") \
            from None
    finally:
        reader.stop()


class _LineTap:
    """Iterates a text file like the file itself does, remembering the last line read."""

    def __init__(self, file: TextIO) -> None:
        self._file = file
        self.line = ""

    def __iter__(self) -> Iterator[str]:
        for line in self._file:
            self.line = line
            yield line

    def close(self) -> None:
        self._file.close()

    @property
    def closed(self) -> bool:
        return self._file.closed


class CandumpLogReader(CanutilsLogReader):
    """python-can's candump `-L` reader, keeping the error class and data of error frames.

    python-can's reader returns every error frame as a bare `is_error_frame` message; the
    line it came from still holds `CAN_ERR_FLAG | class` and the 8 data bytes of
    linux/can/error.h, which `.pcap` conversion and `--decode` want.  Everything else is
    python-can's parser unchanged.
    """

    def __init__(self, file: str | Path | TextIO, **kwargs: Any) -> None:
        super().__init__(file, **kwargs)
        self.file = self._tap = _LineTap(self.file)  # type: ignore[assignment]

    def __iter__(self) -> Generator[can.Message, None, None]:
        for msg in super().__iter__():
            if msg.is_error_frame:
                frame = self._tap.line.split()[2]
                ident, _, data = frame.partition("#")
                msg.arbitration_id = int(ident, 16) & CAN_ERR_MASK
                msg.data = bytearray.fromhex(data)
                msg.dlc = len(msg.data)
                msg.channel = self._tap.line.split()[1]
            yield msg


def _open_reader(path: Path, suffix: str) -> can.io.generic.MessageReader:
    if suffix == ".log":
        return CandumpLogReader(path)
    return can.LogReader(path)  # .pcap: harness.pcap registers its reader


def _reason(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__


# ---------------------------------------------------------------------------------- filters

_FILTER_RE = re.compile(r"^([0-9A-Fa-f]{1,8})([:~])([0-9A-Fa-f]{1,8})$")


@dataclass(frozen=True)
class CanFilter:
    """One candump filter: `id:mask` matches `rx_id & mask == id & mask`, `id~mask` inverts.

    Ids and masks are SocketCAN `can_id` words, so the flags CAN_EFF_FLAG (0x80000000) and
    CAN_RTR_FLAG (0x40000000) can be part of both, exactly as with candump.
    """

    can_id: int
    mask: int
    inverse: bool = False
    text: str = ""

    def matches(self, msg: can.Message) -> bool:
        """Does the data or remote frame `msg` pass this filter?"""
        rx = msg.arbitration_id & (CAN_EFF_MASK if msg.is_extended_id else CAN_SFF_MASK)
        if msg.is_extended_id:
            rx |= CAN_EFF_FLAG
        if msg.is_remote_frame:
            rx |= CAN_RTR_FLAG
        hit = (rx & self.mask) == (self.can_id & self.mask)
        return hit != self.inverse


def parse_filter(text: str) -> CanFilter:
    """candump syntax `ID:MASK` or `ID~MASK`, hex.  An id of more than 3 digits is extended
    (as in candump's log format; candump itself sets CAN_EFF_FLAG for 8-digit ids)."""
    m = _FILTER_RE.match(text.strip())
    if not m:
        raise UsageError(f"bad filter {text!r}: expected ID:MASK or ID~MASK in hex "
                         f"(candump syntax), e.g. 181:7FF or 700~780")
    id_text, op, mask_text = m.groups()
    can_id, mask = int(id_text, 16), int(mask_text, 16)
    if len(id_text) > 3:
        can_id |= CAN_EFF_FLAG
    return CanFilter(can_id, mask, op == "~", text)


def apply_filters(msgs: Iterable[can.Message],
                  filters: list[CanFilter]) -> Iterator[can.Message]:
    """Frames that match any filter (SocketCAN's rule); all frames with no filter.

    Error frames always pass: candump selects them with a separate error mask (`#...`),
    which this command does not take, and the statistics count them.
    """
    for msg in msgs:
        if not filters or msg.is_error_frame or any(f.matches(msg) for f in filters):
            yield msg


# ---------------------------------------------------------------------------------- decoding


def decode_line(msg: can.Message) -> str | None:
    """The frame's signals as `NAME sig=value unit ...` with the DBC, or None if unknown."""
    from harness.dbc import database

    if msg.is_error_frame or msg.is_remote_frame:
        return None
    db = database()
    try:
        dbmsg = db.get_message_by_frame_id(msg.arbitration_id)
    except KeyError:
        return None
    if dbmsg.is_extended_frame != msg.is_extended_id:
        return None
    try:
        values = dbmsg.decode(bytes(msg.data), decode_choices=True)
    except Exception as exc:  # noqa: BLE001 - a malformed frame is shown, not fatal
        return f"{dbmsg.name} cannot decode: {_reason(exc)}"
    parts = []
    for sig in dbmsg.signals:
        value = values[sig.name]
        unit = f" {sig.unit}" if sig.unit else ""
        shown = f"{value:.9g}" if isinstance(value, float) else str(value)
        parts.append(f"{sig.name}={shown}{unit}")
    return f"{dbmsg.name} " + " ".join(parts)


# ---------------------------------------------------------------------------------- statistics


def default_frame_bits(msg: can.Message) -> int:
    """Exact bits of `msg` on the wire, SOF to the end of the intermission."""
    from emulator.can.frame import Frame, frame_bits

    if msg.is_remote_frame:
        frame = Frame(msg.arbitration_id, b"", msg.is_extended_id, True, msg.dlc)
    else:
        frame = Frame(msg.arbitration_id, bytes(msg.data), msg.is_extended_id, False)
    return frame_bits(frame)


@dataclass
class IdStats:
    """Per-identifier counts and periods (seconds)."""

    can_id: int
    extended: bool
    count: int = 0
    times_ns: list[int] = field(default_factory=list, repr=False)
    # Latency from the end of the latest SYNC to this frame's end, for frames after a SYNC.
    after_sync_ns: list[int] = field(default_factory=list, repr=False)

    @property
    def sync_latency_mean_s(self) -> float | None:
        a = self.after_sync_ns
        return statistics.fmean(a) / 1e9 if a else None

    @property
    def sync_latency_max_s(self) -> float | None:
        return max(self.after_sync_ns) / 1e9 if self.after_sync_ns else None

    def periods_s(self) -> list[float]:
        t = self.times_ns
        return [(b - a) / 1e9 for a, b in zip(t, t[1:], strict=False)]

    @property
    def mean_period_s(self) -> float | None:
        p = self.periods_s()
        return statistics.fmean(p) if p else None

    @property
    def jitter_std_s(self) -> float | None:
        p = self.periods_s()
        return statistics.pstdev(p) if len(p) > 1 else (0.0 if p else None)

    @property
    def jitter_pp_s(self) -> float | None:
        p = self.periods_s()
        return max(p) - min(p) if p else None


@dataclass
class LoadWindow:
    """Bus load in one window [start, start + window)."""

    start_s: float
    frames: int
    bits: int
    load_pct: float
    partial: bool = False


@dataclass
class TraceStats:
    """Statistics of one trace."""

    frames: int = 0
    error_frames: int = 0
    first_ns: int | None = None
    last_ns: int | None = None
    ids: dict[tuple[bool, int], IdStats] = field(default_factory=dict)
    windows: list[LoadWindow] = field(default_factory=list)
    bitrate: int = 1_000_000
    window_s: float = 1.0


def compute_stats(msgs: Iterable[can.Message], window_s: float = 1.0,
                  bitrate: int = 1_000_000,
                  bits_of: Callable[[can.Message], int] = default_frame_bits) -> TraceStats:
    """Per-id counts and periods, latency after SYNC, error frames, and bus load per window.

    Latency after SYNC: for every frame that follows a SYNC, the time from the end of the
    latest SYNC to the end of the frame (how late synchronous PDOs and set-points come in
    the cycle); SYNC itself has none.

    Windows start at the first frame's timestamp.  A frame belongs to the window holding its
    timestamp (its end of frame).  Load = sum of the window's frame bits / (bitrate * window);
    error frames are counted but add no bits (a trace holds neither their length nor the bits
    of the frame they destroyed).
    """
    if window_s <= 0 or not math.isfinite(window_s):
        raise UsageError(f"--window must be a positive number of seconds, got {window_s}")
    if bitrate <= 0:
        raise UsageError(f"--bitrate must be positive, got {bitrate}")
    window_ns = round(window_s * 1e9)
    st = TraceStats(bitrate=bitrate, window_s=window_s)
    win_bits: dict[int, int] = {}
    win_frames: dict[int, int] = {}
    last_sync: int | None = None
    for msg in msgs:
        t = message_ns(msg)
        if st.first_ns is None:
            st.first_ns = t
        st.last_ns = t
        if msg.is_error_frame:
            st.error_frames += 1
            continue
        st.frames += 1
        key = (bool(msg.is_extended_id), msg.arbitration_id)
        ids = st.ids.get(key)
        if ids is None:
            ids = st.ids[key] = IdStats(msg.arbitration_id, key[0])
        ids.count += 1
        ids.times_ns.append(t)
        if key == (False, SYNC_ID):
            last_sync = t
        elif last_sync is not None:
            ids.after_sync_ns.append(t - last_sync)
        k = (t - st.first_ns) // window_ns
        win_bits[k] = win_bits.get(k, 0) + bits_of(msg)
        win_frames[k] = win_frames.get(k, 0) + 1
    if st.first_ns is not None and st.last_ns is not None:
        last_k = (st.last_ns - st.first_ns) // window_ns
        for k in range(last_k + 1):
            bits = win_bits.get(k, 0)
            st.windows.append(LoadWindow(
                start_s=(st.first_ns + k * window_ns) / 1e9, frames=win_frames.get(k, 0),
                bits=bits, load_pct=100.0 * bits / (bitrate * window_s),
                partial=k == last_k))
    return st


def _ms(x: float | None) -> str:
    return "-" if x is None else f"{x * 1e3:.6f}"


def format_stats(st: TraceStats, out: TextIO) -> None:
    """Human-readable tables of `st`."""
    from harness.dbc import database

    span = ((st.last_ns or 0) - (st.first_ns or 0)) / 1e9
    out.write(f"frames {st.frames}, error frames {st.error_frames}, span {span:.6f} s\n")
    out.write(f"{'id':>10} {'name':<16} {'count':>7} {'mean period ms':>15} "
              f"{'jitter std ms':>14} {'jitter p-p ms':>14} {'after SYNC mean ms':>19} "
              f"{'max ms':>10}\n")
    names = {m.frame_id: m.name for m in database().messages}
    for (ext, cid), s in sorted(st.ids.items()):
        ident = f"{cid:08X}" if ext else f"{cid:03X}"
        name = "" if ext else names.get(cid, "")
        out.write(f"{ident:>10} {name:<16} {s.count:>7} {_ms(s.mean_period_s):>15} "
                  f"{_ms(s.jitter_std_s):>14} {_ms(s.jitter_pp_s):>14} "
                  f"{_ms(s.sync_latency_mean_s):>19} {_ms(s.sync_latency_max_s):>10}\n")
    out.write(f"bus load at {st.bitrate} bit/s over {st.window_s:g} s windows "
              f"(exact frame bits incl. stuffing and intermission):\n")
    for w in st.windows:
        note = " (partial window, load over the full window)" if w.partial else ""
        out.write(f"  {w.start_s:.6f}  frames {w.frames:>7}  bits {w.bits:>10}  "
                  f"load {w.load_pct:7.3f} %{note}\n")
    if st.windows:
        loads = [w.load_pct for w in st.windows]
        out.write(f"  mean {statistics.fmean(loads):.3f} %, max {max(loads):.3f} %\n")
