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
from pathlib import Path
from types import TracebackType
from typing import Any

import can
from can.io.canutils import CanutilsLogWriter
from can.io.generic import MessageWriter

from harness.errors import UsageError
from harness.pcap import CAN_ERR_BUSERROR, CAN_ERR_FLAG, CAN_ERR_MASK, PcapWriter

SUPPORTED = (".log", ".asc", ".blf", ".csv", ".pcap")


class CandumpLogWriter(CanutilsLogWriter):
    """candump `-L` writer that keeps what python-can's writer drops.

    - Error frames: python-can writes every error frame as `20000080#...`; this writes the
      message's SocketCAN error class (`arbitration_id`) and data as candump does, with
      CAN_ERR_BUSERROR added: python-can's reader recognises an error frame only by that bit
      and would read e.g. a controller-state frame `20000204#...` as an extended data frame.
      The exact class (without the added bit) is kept by `.pcap`, `.blf` and `.csv`.
    - Remote frames: the DLC is written (`123#R5`), as can-utils >= 2020 and python-can's and
      cantools' readers understand; python-can writes a bare `R`, which reads back as DLC 0.
    """

    def on_message_received(self, msg: can.Message) -> None:
        if not (msg.is_error_frame or (msg.is_remote_frame and msg.dlc)):
            super().on_message_received(msg)
            return
        if self.last_timestamp is None:
            self.last_timestamp = msg.timestamp or 0.0
        # Same clamping rule as the base class: never go back in time.
        ts = self.last_timestamp if (msg.timestamp is None or msg.timestamp < self.last_timestamp) \
            else msg.timestamp
        channel = msg.channel if msg.channel is not None else self.channel
        if isinstance(channel, int) or (isinstance(channel, str) and channel.isdigit()):
            channel = f"can{channel}"
        if msg.is_error_frame:
            can_id = CAN_ERR_FLAG | CAN_ERR_BUSERROR | (msg.arbitration_id & CAN_ERR_MASK)
            line = f"({ts:f}) {channel} {can_id:08X}#{bytes(msg.data).hex().upper()}\n"
        else:
            ident = f"{msg.arbitration_id:08X}" if msg.is_extended_id \
                else f"{msg.arbitration_id:03X}"
            line = f"({ts:f}) {channel} {ident}#R{msg.dlc} {'R' if msg.is_rx else 'T'}\n"
        self.file.write(line)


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


def _open(path: Path, suffix: str, **kwargs: Any) -> MessageWriter:
    if suffix == ".log":
        return CandumpLogWriter(path, **kwargs)
    if suffix == ".asc":
        return WholeSecondASCWriter(path, **kwargs)
    try:
        return can.Logger(path, **kwargs)
    except ValueError:
        if suffix != ".pcap":
            raise
        # The entry point is only visible once the package is installed (pip install -e .);
        # the class is ours either way.
        return PcapWriter(path, **kwargs)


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

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()
