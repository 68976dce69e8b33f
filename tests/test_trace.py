"""`robodoc-emu trace`: filters, printing, decoding, statistics and bad input."""

from __future__ import annotations

import struct

import can
import pytest
from test_trace_roundtrip import EPOCH_NS, run_cli, synthetic

from emulator.can.frame import Frame, frame_bits
from emulator.can.message import SimMessage
from firmware import canmatrix as cm
from harness.errors import UsageError
from harness.trace import apply_filters, compute_stats, parse_filter, read_trace
from harness.tracewriter import TraceWriter


def msg(can_id: int, ext: bool = False, rtr: bool = False, data: bytes = b"") -> can.Message:
    return can.Message(arbitration_id=can_id, is_extended_id=ext, is_remote_frame=rtr,
                       data=data, dlc=len(data))


def passes(spec: str, m: can.Message) -> bool:
    return bool(list(apply_filters([m], [parse_filter(spec)])))


def test_filter_semantics_follow_socketcan():
    assert passes("181:7FF", msg(0x181)) and not passes("181:7FF", msg(0x182))
    assert passes("180:780", msg(0x1FF)) and not passes("180:780", msg(0x200))
    assert not passes("080~7FF", msg(0x080)) and passes("080~7FF", msg(0x181))
    # 8 digits: extended (CAN_EFF_FLAG set in the id); mask with EFF = extended only
    assert passes("92345678:DFFFFFFF", msg(0x12345678, ext=True))
    assert not passes("92345678:DFFFFFFF", msg(0x678))
    assert passes("12345678:1FFFFFFF", msg(0x12345678, ext=True))
    # RTR flag in the mask selects remote frames only
    assert passes("40000123:400007FF", msg(0x123, rtr=True))
    assert not passes("40000123:400007FF", msg(0x123))
    # several filters are OR-ed; error frames always pass
    fs = [parse_filter("080:7FF"), parse_filter("181:7FF")]
    ms = [msg(0x80), msg(0x181), msg(0x701), can.Message(is_error_frame=True)]
    assert [m.arbitration_id for m in apply_filters(ms, fs)] == [0x80, 0x181, 0]


@pytest.mark.parametrize("bad", ["", "181", "181:", ":7FF", "18G:7FF", "181#7FF",
                                 "181:7FF:1", "123456789:7FF", "0x181:7FF", "181 7FF"])
def test_bad_filter_rejected(bad):
    with pytest.raises(UsageError, match="bad filter"):
        parse_filter(bad)


@pytest.fixture
def log(tmp_path):
    path = tmp_path / "trace.log"
    with TraceWriter(path) as w:
        for m in synthetic():
            w(m)
    return path


def test_prints_candump_lines(log, capsys):
    assert run_cli(["trace", str(log), "--filter", "100:7F0"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("(1767225600.124580) ") and " can0 100# R" in out[0]
    assert sum(" can0 10" in ln for ln in out) == 9
    assert sum("#" in ln and ln.split()[2].startswith("2000") for ln in out) == 3  # errors


def test_decode_prints_signals_with_units(tmp_path, capsys):
    path = tmp_path / "t.log"
    pos = cm.message("ACC2_POSITION")
    hb = cm.message("SP_HEARTBEAT")
    with TraceWriter(path) as w:
        w(can.Message(timestamp=10.0, arbitration_id=pos.frame_id, is_extended_id=False,
                      data=pos.codec.pack(1_234_567, -500_000)))
        w(can.Message(timestamp=10.1, arbitration_id=hb.frame_id, is_extended_id=False,
                      data=hb.codec.pack(cm.STATE_PREOPERATIONAL, 0)))
    assert run_cli(["trace", str(path), "--decode"]) == 0
    out = capsys.readouterr().out
    assert "ACC2_POSITION z_pos=0.1234567 m roll_pos=-0.5 rad" in out
    assert "SP_HEARTBEAT state=PreOperational reserved=0" in out


def test_stats_bus_load_equals_sum_of_frame_bits(tmp_path, capsys):
    """A saturated-looking schedule over 2.5 windows; load = independent sum of bits."""
    path = tmp_path / "t.pcap"
    rows = []
    t = EPOCH_NS
    for k in range(3000):
        t += 97_000 + (k % 7) * 1_111
        data = struct.pack("<II", k * 2654435761 & 0xFFFFFFFF, k)[: k % 9]
        ext = k % 5 == 0
        rows.append(SimMessage(timestamp=t / 1e9, timestamp_ns=t,
                               arbitration_id=(0x1234500 if ext else 0x180) + k % 4,
                               is_extended_id=ext, data=data, channel="can0"))
    rows.append(SimMessage(timestamp=t / 1e9, timestamp_ns=t + 1, arbitration_id=0x88,
                           is_error_frame=True, data=bytes(8), channel="can0"))
    with TraceWriter(path) as w:
        for m in rows:
            w(m)
    window_ns = 100_000_000
    st = compute_stats(read_trace(path), window_s=0.1, bitrate=500_000)
    first = rows[0].timestamp_ns
    for i, win in enumerate(st.windows):
        lo, hi = first + i * window_ns, first + (i + 1) * window_ns
        bits = sum(frame_bits(Frame(m.arbitration_id, bytes(m.data), m.is_extended_id))
                   for m in rows if not m.is_error_frame and lo <= m.timestamp_ns < hi)
        assert win.bits == bits
        assert win.load_pct == pytest.approx(100 * bits / (500_000 * 0.1), rel=1e-12)
    assert sum(w.frames for w in st.windows) == 3000
    assert st.error_frames == 1
    s = st.ids[(False, 0x181)]
    assert s.count == sum(1 for m in rows if m.arbitration_id == 0x181)
    times = [m.timestamp_ns for m in rows if m.arbitration_id == 0x181]
    periods = [(b - a) / 1e9 for a, b in zip(times, times[1:], strict=False)]
    assert s.mean_period_s == pytest.approx(sum(periods) / len(periods))
    assert s.jitter_pp_s == pytest.approx(max(periods) - min(periods))
    # the command prints the same numbers
    assert run_cli(["trace", str(path), "--stats", "--window", "0.1", "--bitrate", "500000"]) == 0
    out = capsys.readouterr().out
    assert f"load {st.windows[0].load_pct:7.3f} %" in out
    assert "error frames 1" in out and "ACC1_POSITION" in out


def test_convert_each_format_reads_back(log, tmp_path, capsys):
    ref = [(m.arbitration_id, m.is_error_frame) for m in read_trace(log)]
    for ext in (".log", ".asc", ".blf", ".csv", ".pcap"):
        out = tmp_path / f"c{ext}"
        assert run_cli(["trace", str(log), "--convert", str(out)]) == 0
        got = [(m.arbitration_id, m.is_error_frame) for m in read_trace(out)]
        assert [g for g in got if not g[1]] == [r for r in ref if not r[1]], ext
        assert sum(g[1] for g in got) == 3


def _bad_inputs(tmp_path, log):
    (tmp_path / "garbage.log").write_text("this is not a candump line\n")
    (tmp_path / "garbage.pcap").write_bytes(b"\x00" * 40)
    (tmp_path / "trunc.pcap").write_bytes(b"")
    full = tmp_path / "full.pcap"
    assert run_cli(["trace", str(log), "--convert", str(full)]) == 0
    (tmp_path / "cut.pcap").write_bytes(full.read_bytes()[:70])
    # (python-can reads b"LOGG" + b"\xff" * 100 as an empty BLF; zeroed header sizes fail)
    (tmp_path / "garbage.blf").write_bytes(b"LOGG" + bytes(300))
    (tmp_path / "garbage.csv").write_text("timestamp,arbitration_id\nabc,xyz\n")
    (tmp_path / "binary.log").write_bytes(b"\xff\xfe\x00\x81" * 50)
    return [
        ([str(tmp_path / "x.xyz")], "unknown trace format '.xyz'"),
        ([str(tmp_path / "noext")], "unknown trace format"),
        ([str(tmp_path / "missing.log")], "no such file"),
        ([str(tmp_path)], "unknown trace format"),
        ([str(tmp_path / "garbage.log")], "corrupt .log trace"),
        ([str(tmp_path / "binary.log")], "trace"),
        ([str(tmp_path / "garbage.pcap")], "not a valid .pcap trace"),
        ([str(tmp_path / "trunc.pcap")], "not a valid .pcap trace"),
        ([str(tmp_path / "cut.pcap")], "corrupt .pcap trace"),
        ([str(tmp_path / "garbage.blf")], ".blf trace"),
        ([str(tmp_path / "garbage.csv")], ".csv trace"),
        ([str(log), "--filter", "12G:7FF"], "bad filter '12G:7FF'"),
        ([str(log), "--filter", "181"], "bad filter"),
        ([str(log), "--convert", str(tmp_path / "out.foo")], "unknown trace format '.foo'"),
        ([str(log), "--convert", str(tmp_path / "no" / "out.log")], "cannot write"),
        ([str(log), "--stats", "--window", "0"], "--window"),
        ([str(log), "--stats", "--bitrate", "-1"], "--bitrate"),
    ]


def test_bad_input_one_line_exit_2(log, tmp_path, capsys):
    cases = _bad_inputs(tmp_path, log)
    capsys.readouterr()
    for argv, needle in cases:
        rc = run_cli(["trace", *argv])
        cap = capsys.readouterr()
        assert rc == 2, (argv, cap.err)
        assert cap.err.count("\n") == 1 and "Traceback" not in cap.err, (argv, cap.err)
        assert cap.err.startswith("robodoc-emu trace: error: ") and needle in cap.err, \
            (argv, cap.err)


def test_progress_bar_steps_leave_the_trace_unchanged(tmp_path):
    """The CLI's progress loop stops SimPy every 0.5 s of simulated time: same trace bytes and
    the same end time as one uninterrupted run."""
    from harness.run import RunSpec, execute

    spec = RunSpec("move", seed=1, max_sim_s=1.3)
    a = execute(spec, tmp_path / "a", progress=False)
    b = execute(spec, tmp_path / "b", progress=True)
    assert a.sim_time_s == b.sim_time_s == pytest.approx(1.3)
    trace = [(tmp_path / d / "trace.log").read_bytes() for d in ("a", "b")]
    assert trace[0] == trace[1] and len(trace[0]) > 10_000
