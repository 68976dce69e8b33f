"""pcap (LINKTYPE_CAN_SOCKETCAN, ns magic): plugin registration, exact round trip, dpkt's
independent view of the bytes, .log -> .pcap equivalence and Wireshark's CANopen dissector."""

from __future__ import annotations

import re
import shutil
import struct
import subprocess
import tomllib
from decimal import Decimal
from importlib.metadata import entry_points
from pathlib import Path

import can
import dpkt
import pytest
from test_trace_roundtrip import EPOCH_NS, run_cli, synthetic

from emulator.can.message import SimMessage
from firmware import canmatrix as cm
from harness.pcap import PcapReader, PcapWriter
from harness.tracewriter import TraceWriter

EFF, RTR, ERR = 0x80000000, 0x40000000, 0x20000000
ROOT = Path(__file__).resolve().parents[1]


def expected_can_id(m: can.Message) -> int:
    if m.is_error_frame:
        return ERR | m.arbitration_id
    return (EFF if m.is_extended_id else 0) | (RTR if m.is_remote_frame else 0) | m.arbitration_id


def dpkt_records(path) -> list[tuple[int, int, int, bytes]]:
    """(ns, can_id word, len, 8 data bytes) per record, parsed with dpkt + struct only."""
    with open(path, "rb") as f:
        head = f.read(4)
        f.seek(0)
        rd = dpkt.pcap.Reader(f)
        assert rd.datalink() == 227
        out = []
        for ts, buf in rd:
            assert isinstance(ts, Decimal)  # dpkt gives Decimal for the ns magic
            assert len(buf) == 16
            can_id, length, pad, res0, res1 = struct.unpack(">IBBBB", buf[:8])
            assert (pad, res0, res1) == (0, 0, 0)
            out.append((int(ts * 10**9), can_id, length, buf[8:]))
    assert struct.unpack("<I", head)[0] == 0xA1B23C4D  # nanosecond magic (native LE)
    return out


def test_entry_points_declared_for_other_python_can_users():
    """pyproject.toml declares the plugin for python-can (read from the file, so a plain
    checkout checks the same as an installed package), naming classes that exist."""
    eps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["entry-points"]
    assert eps["can.io.message_writer"] == {".pcap": "harness.pcap:PcapWriter"}
    assert eps["can.io.message_reader"] == {".pcap": "harness.pcap:PcapReader"}
    installed = {ep.name: ep.value for ep in entry_points(group="can.io.message_writer")}
    assert installed.get(".pcap", "harness.pcap:PcapWriter") == "harness.pcap:PcapWriter"


def test_logger_and_logreader_pick_pcap(tmp_path):
    """With harness.pcap imported, python-can's own factories choose our classes, installed
    package or not."""
    path = tmp_path / "x.pcap"
    with can.Logger(path) as w:
        assert isinstance(w, PcapWriter)
        w(can.Message(timestamp=1.5, arbitration_id=0x80, is_extended_id=False, data=b"\x01"))
    reader = can.LogReader(path)
    assert isinstance(reader, PcapReader)
    (m,) = list(reader)
    assert (m.arbitration_id, bytes(m.data), m.timestamp_ns) == (0x80, b"\x01", 1_500_000_000)


def test_direct_write_keeps_every_nanosecond(tmp_path):
    msgs = synthetic()
    path = tmp_path / "trace.pcap"
    with TraceWriter(path) as w:
        for m in msgs:
            w(m)
    back = list(PcapReader(path))
    recs = dpkt_records(path)
    assert len(back) == len(recs) == len(msgs)
    for a, b, (ns, can_id, length, data) in zip(msgs, back, recs, strict=True):
        assert b.timestamp_ns == ns == a.timestamp_ns
        assert can_id == expected_can_id(a)
        assert length == (8 if a.is_error_frame else a.dlc)
        payload = b"" if a.is_remote_frame else bytes(a.data)
        assert data == payload.ljust(8, b"\0")
        assert (b.arbitration_id, b.is_extended_id and not a.is_error_frame,
                b.is_remote_frame, b.is_error_frame, b.dlc, bytes(b.data)) == \
            (a.arbitration_id, a.is_extended_id and not a.is_error_frame, a.is_remote_frame,
             a.is_error_frame, length, payload)


_LOG_LINE = re.compile(r"^\((\d+)\.(\d{6})\) (\S+) ([0-9A-F]+)#(R\d?|[0-9A-F]*)")


def parse_log_text(path) -> list[tuple[int, int, int, bytes]]:
    """The candump log as (ns, can_id word, len, data), from the text itself."""
    out = []
    for line in path.read_text().splitlines():
        sec, usec, _chan, ident, data = _LOG_LINE.match(line).groups()
        word = int(ident, 16)
        if len(ident) > 3 and not word & ERR:
            word |= EFF
        if data.startswith("R"):
            word |= RTR
            length, payload = int(data[1:] or 0), b""
        else:
            payload = bytes.fromhex(data)
            length = len(payload)
        out.append((int(sec) * 10**9 + int(usec) * 1000, word, length, payload))
    return out


def test_pcap_converted_from_log_matches_log_to_the_nanosecond(tmp_path, capsys):
    log = tmp_path / "trace.log"
    with TraceWriter(log) as w:
        for m in synthetic():
            w(m)
    pcap = tmp_path / "trace.pcap"
    assert run_cli(["trace", str(log), "--convert", str(pcap)]) == 0
    want = parse_log_text(log)
    got = [(ns, cid, n, b"" if cid & RTR else d[:n]) for ns, cid, n, d in dpkt_records(pcap)]
    assert got == want
    # and python-can's reader of the log agrees with our reader of the pcap
    for a, b in zip(can.LogReader(log), PcapReader(pcap), strict=True):
        assert b.timestamp_ns == int(Decimal(repr(a.timestamp)) * 10**9)
        assert (a.is_error_frame, a.is_remote_frame) == (b.is_error_frame, b.is_remote_frame)
        if not a.is_error_frame:
            assert (a.arbitration_id, a.is_extended_id, a.dlc, bytes(a.data)) == \
                (b.arbitration_id, b.is_extended_id, b.dlc, bytes(b.data))


def canopen_frames() -> list[SimMessage]:
    """NMT start all, SYNC, a TPDO (ACC1_POSITION) and ACC1's heartbeat, from the matrix."""
    t = EPOCH_NS
    out = []
    for name, raw in [("NMT", (cm.NMT_START, 0)), ("SYNC", (1,)),
                      ("ACC1_POSITION", (1000, -2000)),
                      ("ACC1_HEARTBEAT", (cm.STATE_OPERATIONAL, 0))]:
        m = cm.message(name)
        t += 150_123
        out.append(SimMessage(timestamp=t / 1e9, timestamp_ns=t, arbitration_id=m.frame_id,
                              is_extended_id=False, data=m.codec.pack(*raw), channel="can0"))
    return out


TSHARK_CANOPEN = ["-d", "can.subdissector,canopen"]


@pytest.mark.skipif(shutil.which("tshark") is None,
                    reason="tshark not installed (apt-get install tshark)")
def test_tshark_names_canopen_frames(tmp_path):
    path = tmp_path / "trace.pcap"
    with TraceWriter(path) as w:
        for m in canopen_frames():
            w(m)
    res = subprocess.run(["tshark", "-r", str(path), *TSHARK_CANOPEN, "-T", "fields",
                          "-e", "frame.time_epoch", "-e", "_ws.col.Protocol",
                          "-e", "_ws.col.Info"],
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    rows = [ln.split("\t") for ln in res.stdout.splitlines()]
    assert len(rows) == 4
    assert all(r[1] == "CANopen" for r in rows), rows
    info = [r[2] for r in rows]
    assert info[0].startswith("NMT") and "Start" in info[0]
    assert info[1].startswith("SYNC")
    assert info[2].startswith("PDO1 (tx)")
    assert info[3].startswith("NMT Error Control") and "Operational" in info[3]  # heartbeat
    assert rows[0][0] == "1767225600.000150123"  # Wireshark sees the ns timestamp


@pytest.mark.skipif(shutil.which("tshark") is None,
                    reason="tshark not installed (apt-get install tshark)")
def test_tshark_reads_error_frames(tmp_path):
    path = tmp_path / "trace.pcap"
    with TraceWriter(path) as w:
        for m in synthetic():
            w(m)
    res = subprocess.run(["tshark", "-r", str(path), "-T", "fields", "-e", "can.flags.err",
                          "-e", "can.err.prot"], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    flags = [ln.split("\t")[0] for ln in res.stdout.splitlines()]
    assert flags.count("1") + flags.count("True") == 3


def test_reader_rejects_other_link_types(tmp_path):
    path = tmp_path / "eth.pcap"
    with open(path, "wb") as f:
        dpkt.pcap.Writer(f, linktype=dpkt.pcap.DLT_EN10MB).writepkt(b"\0" * 60, ts=1.0)
    with pytest.raises(ValueError, match="link type 1"):
        PcapReader(path)
