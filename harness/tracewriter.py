"""`TraceWriter`: a bus listener that writes every frame through python-can's writers.

The format follows the file extension, as python-can chooses it:

| ext | writer | notes |
|---|---|---|
| `.log` | `can.CanutilsLogWriter` (candump `-L`) | the default; see `CandumpLogWriter` |
| `.asc` | `can.ASCWriter` (Vector ASCII) | measurement starts at the whole second |
| `.blf` | `can.BLFWriter` (Vector binary) | |
| `.csv` | `can.CSVWriter` | |
| `.pcap` | `harness.pcap.PcapWriter` (python-can plugin) | ns timestamps from `timestamp_ns` |

Messages arrive in time order (the bus hands them over at their end of frame).
"""

from __future__ import annotations

import math
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import can
from can.io.generic import MessageWriter, TextIOMessageWriter

from harness.errors import UsageError
from harness.pcap import CAN_ERR_BUSERROR, CAN_ERR_FLAG, CAN_ERR_MASK

SUPPORTED = (".log", ".asc", ".blf", ".csv", ".pcap")


class CandumpLogWriter(TextIOMessageWriter):
    """candump `-L` log writer (`(seconds.micros) channel ID#DATA`), one line per message.

    Written here rather than through python-can's `CanutilsLogWriter` because that one drops
    what a trace of this emulator must keep:
    - timestamps: from the message's integer `timestamp_ns` where it has one, rounded to the
      microsecond exactly (the float `timestamp` near 1.7e9 s only resolves ~0.24 us);
    - error frames: the message's SocketCAN error class (`arbitration_id`) and data, with
      CAN_ERR_BUSERROR added, since python-can's reader recognises an error frame only by
      that bit (it would read e.g. a controller-state frame `20000204#...` as an extended
      data frame); the exact class is kept by `.pcap`, `.blf` and `.csv`;
    - remote frames: the DLC (`123#R5`), which can-utils >= 2020, python-can's and cantools'
      readers understand.
    Data frames end in ` R` (received) or ` T`, as python-can writes and reads them.
    """

    def __init__(self, file: str | Path, channel: str = "can0", **kwargs: Any) -> None:
        super().__init__(file, mode="w", **kwargs)
        self.channel = channel

    @staticmethod
    def _stamp(msg: can.Message) -> str:
        ns = getattr(msg, "timestamp_ns", None)
        if ns is None:
            return f"{msg.timestamp or 0.0:f}"
        us = (ns + 500) // 1000
        return f"{us // 1_000_000}.{us % 1_000_000:06d}"

    def on_message_received(self, msg: can.Message) -> None:
        channel = msg.channel if msg.channel is not None else self.channel
        if isinstance(channel, int) or (isinstance(channel, str) and channel.isdigit()):
            channel = f"can{channel}"
        head = f"({self._stamp(msg)}) {channel} "
        if msg.is_error_frame:
            can_id = CAN_ERR_FLAG | CAN_ERR_BUSERROR | (msg.arbitration_id & CAN_ERR_MASK)
            self.file.write(f"{head}{can_id:08X}#{bytes(msg.data).hex().upper()}\n")
            return
        ident = f"{msg.arbitration_id:08X}" if msg.is_extended_id \
            else f"{msg.arbitration_id:03X}"
        body = f"R{msg.dlc or ''}" if msg.is_remote_frame else bytes(msg.data).hex().upper()
        self.file.write(f"{head}{ident}#{body} {'R' if msg.is_rx else 'T'}\n")


class WholeSecondASCWriter(can.ASCWriter):
    """ASC writer whose measurement starts at the whole second before the first frame.

    python-can writes the start ("Begin Triggerblock") with millisecond resolution and the
    frames relative to the first one, so absolute times read back lose the sub-millisecond
    part of the first timestamp; a whole-second start keeps every microsecond.
    """

    def on_message_received(self, msg: can.Message) -> None:
        if not self.header_written and msg.timestamp:
            self.log_event("measurement starts at the whole second before the first frame",
                           float(math.floor(msg.timestamp)))
        super().on_message_received(msg)

    def stop(self) -> None:
        """Close, then date the header by the measurement, not by the wall clock.

        python-can writes `date` from the time the file was opened and `Begin Triggerblock`
        in local time; both are rewritten from the first frame's time in UTC, so the same run
        gives the same bytes anywhere."""
        name = getattr(self.file, "name", None)
        started = self.started if self.header_written else None
        super().stop()
        if not isinstance(name, str) or started is None:
            return
        stamp = self._format_header_datetime(datetime.fromtimestamp(started, UTC))
        path = Path(name)
        lines = path.read_text().split("\n")
        for i, line in enumerate(lines[:8]):
            if line.startswith("date "):
                lines[i] = f"date {stamp}"
            elif line.startswith("Begin Triggerblock "):
                lines[i] = f"Begin Triggerblock {stamp}"
        path.write_text("\n".join(lines))


def _open(path: Path, suffix: str, **kwargs: Any) -> MessageWriter:
    if suffix == ".log":
        return CandumpLogWriter(path, **kwargs)
    if suffix == ".asc":
        return WholeSecondASCWriter(path, **kwargs)
    return can.Logger(path, **kwargs)  # .pcap: harness.pcap registers its writer


class TraceWriter:
    """Listener writing every `can.Message` it is called with to `path`, format by extension.

    Raises `UsageError` for an unknown extension or a file that cannot be created.
    """

    def __init__(self, path: str | Path, **kwargs: Any) -> None:
        self.path = Path(path)
        suffix = self.path.suffix.lower()
        if suffix not in SUPPORTED:
            raise UsageError(f"unknown trace format {suffix or '(no extension)'!r} for "
                             f"{self.path}; supported: {' '.join(SUPPORTED)}")
        try:
            self._writer = _open(self.path, suffix, **kwargs)
        except OSError as exc:
            raise UsageError(f"cannot write {self.path}: {exc.strerror or exc}") from None
        self.count = 0

    def __call__(self, msg: can.Message) -> None:
        self._writer.on_message_received(msg)
        self.count += 1

    on_message_received = __call__

    def close(self) -> None:
        """Flush and close the file (idempotent)."""
        if self._writer is not None:
            self._writer.stop()
            self._writer = None  # type: ignore[assignment]

    def __enter__(self) -> TraceWriter:
        return self

    def __exit__(self, *_exc_info: object) -> None:
        self.close()
