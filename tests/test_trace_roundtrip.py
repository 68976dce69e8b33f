"""Traces written through TraceWriter read back unchanged by python-can's readers.

Format limitations found (python-can 4.6), checked below rather than hidden:
- error frames: `.log` and `.asc` readers return a bare error frame (no class, no data;
  `harness.trace.CandumpLogReader` recovers them from `.log`, where the class always carries
  CAN_ERR_BUSERROR so that python-can sees an error frame); `.blf` and `.csv` keep both;
- channel: `.asc` and `.blf` store channel numbers, `.csv` none; only `.log` keeps `can0`.
"""

from __future__ import annotations

import shutil
import subprocess
from decimal import Decimal
from unittest import mock

import can
import pytest

from emulator.can.message import SimMessage
from harness import cli
from harness.errors import UsageError
from harness.trace import CandumpLogReader
from harness.tracewriter import TraceWriter

EPOCH_NS = 1_767_225_600_000_000_000  # 2026-01-01T00:00:00Z


def run_cli(argv: list[str]) -> int:
    """`harness.cli.main` with only the trace and dbc commands registered: the real parser and
    error handling, independent of other commands' imports."""
    mine = {k: v for k, v in cli.COMMANDS.items() if k in ("trace", "dbc")}
    with mock.patch.dict(cli.COMMANDS, mine, clear=True):
        return cli.main(argv)


def synthetic() -> list[SimMessage]:
    """Std/ext data frames dlc 0..8, std/ext remote frames, error frames; ns-level times."""
    msgs: list[SimMessage] = []
    t = EPOCH_NS + 123_456_789

    def add(**kw: object) -> None:
        nonlocal t
        t += 1_000_000 + 123_457 + 211 * len(msgs)  # µs and ns parts, never a .5 µs tie
        msgs.append(SimMessage(timestamp=t / 1e9, timestamp_ns=t, channel="can0", **kw))

    for dlc in range(9):
        add(arbitration_id=0x100 + dlc, is_extended_id=False, data=bytes(range(0xA0, 0xA0 + dlc)))
        add(arbitration_id=0x1ABCDE00 + dlc, is_extended_id=True, data=bytes([0xFF] * dlc))
        add(arbitration_id=0x200 + dlc, is_extended_id=False, is_remote_frame=True, dlc=dlc)
        add(arbitration_id=0x1F000 + dlc, is_extended_id=True, is_remote_frame=True, dlc=dlc)
    add(arbitration_id=0x7FF, is_extended_id=False, data=bytes(8))
    add(arbitration_id=0x1FFFFFFF, is_extended_id=True, data=b"\x55" * 8)
    # SocketCAN error frames: class = CAN_ERR_PROT | CAN_ERR_BUSERROR, data[2] = bit error
    add(arbitration_id=0x88, is_extended_id=False, is_error_frame=True, dlc=8,
        data=bytes([0, 0, 0x01, 0, 0, 0, 0, 0]))
    add(arbitration_id=0xC8, is_extended_id=False, is_error_frame=True, dlc=8,
        data=bytes([0, 0, 0x04, 0, 0, 0, 0, 0]))
    # controller state (CAN_ERR_CRTL | CAN_ERR_CNT, error passive, TEC 128): no bus error bit
    add(arbitration_id=0x204, is_extended_id=False, is_error_frame=True, dlc=8,
        data=bytes([0, 0x20, 0, 0, 0, 0, 128, 0]))
    return msgs


def us(ts: float) -> int:
    """The float's exact value rounded to whole µs (float * 1e6 would round twice)."""
    return int((Decimal(ts) * 1_000_000).to_integral_value())


def write(path, msgs) -> None:
    with TraceWriter(path) as w:
        for m in msgs:
            w(m)


def read(path) -> list[can.Message]:
    kw = {"relative_timestamp": False} if path.suffix == ".asc" else {}
    return list(can.LogReader(path, **kw))


@pytest.mark.parametrize("ext", [".log", ".asc", ".blf", ".csv"])
def test_roundtrip(tmp_path, ext):
    msgs = synthetic()
    path = tmp_path / f"trace{ext}"
    write(path, msgs)
    back = read(path)
    assert len(back) == len(msgs)
    for a, b in zip(msgs, back, strict=True):
        # Timestamp to the microsecond: python-can's writers take the float `timestamp`
        # (within 0.13 µs of timestamp_ns near 1.7e9 s) and keep it to the µs.
        assert us(b.timestamp) == us(a.timestamp), (ext, a)
        assert abs(b.timestamp_ns if hasattr(b, "timestamp_ns") else b.timestamp * 1e9
                   - a.timestamp_ns) < 650, (ext, a)
        assert b.is_error_frame == a.is_error_frame
        if a.is_error_frame:
            if ext in (".blf", ".csv"):
                assert (b.arbitration_id & 0x1FFFFFFF, bytes(b.data)) == \
                    (a.arbitration_id, bytes(a.data))
            continue
        assert (b.arbitration_id, b.is_extended_id, b.is_remote_frame, b.dlc) == \
            (a.arbitration_id, a.is_extended_id, a.is_remote_frame, a.dlc), (ext, a)
        assert bytes(b.data) == bytes(a.data)
        if ext == ".log":
            assert b.channel == "can0"


def test_log_error_frames_keep_class_and_data(tmp_path):
    msgs = synthetic()
    path = tmp_path / "trace.log"
    write(path, msgs)
    text = path.read_text()
    assert "20000088#0000010000000000" in text and "200000C8#0000040000000000" in text
    assert "20000284#0020000000008000" in text  # CAN_ERR_BUSERROR added, see CandumpLogWriter
    assert "200#R0" not in text and "201#R1" in text  # RTR DLC kept, bare R for DLC 0
    errs = [m for m in CandumpLogReader(path) if m.is_error_frame]
    assert [(m.arbitration_id, bytes(m.data)) for m in errs] == \
        [(m.arbitration_id | 0x80, bytes(m.data)) for m in msgs if m.is_error_frame]


def test_log_is_deterministic(tmp_path):
    write(tmp_path / "a.log", synthetic())
    write(tmp_path / "b.log", synthetic())
    assert (tmp_path / "a.log").read_bytes() == (tmp_path / "b.log").read_bytes()


@pytest.mark.skipif(shutil.which("log2asc") is None,
                    reason="can-utils' log2asc not installed (apt-get install can-utils)")
def test_log2asc_accepts_log(tmp_path):
    msgs = synthetic()
    path = tmp_path / "trace.log"
    write(path, msgs)
    out = tmp_path / "trace.asc"
    res = subprocess.run(["log2asc", "-I", str(path), "-O", str(out), "can0"],
                         capture_output=True, text=True, timeout=30)
    assert res.returncode == 0, res.stderr
    lines = [ln.split() for ln in out.read_text().splitlines()[3:] if ln.strip()]
    assert len(lines) == len(msgs)
    assert sum(ln[2] == "ErrorFrame" for ln in lines) == 3
    # log2asc's view of each data/remote frame: id, r/d, dlc
    for m, ln in zip(msgs, lines, strict=True):
        if m.is_error_frame:
            continue
        ident = f"{m.arbitration_id:X}" + ("x" if m.is_extended_id else "")
        assert ln[2] == ident
        assert ln[4] == ("r" if m.is_remote_frame else "d")
        assert int(ln[5]) == m.dlc


def test_unknown_extension_names_supported_list(tmp_path):
    with pytest.raises(UsageError, match=r"'\.trcx'.*\.log \.asc \.blf \.csv \.pcap"):
        TraceWriter(tmp_path / "x.trcx")
    with pytest.raises(UsageError, match="cannot write"):
        TraceWriter(tmp_path / "missing" / "x.log")
