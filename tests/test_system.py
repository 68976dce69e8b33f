"""End-to-end: the `move` scenario on the whole system, judged by the trace and the plant's
ground truth (never by the firmware's beliefs)."""

from __future__ import annotations

import csv
import json
import math
from collections import defaultdict
from pathlib import Path

import can
import cantools
import numpy as np
import pytest

from emulator.config import SystemConfig
from emulator.system import build_system
from firmware import canmatrix as cm
from firmware.commands import ServoOn
from harness.dbc import dbc_text
from harness.run import RunSpec, execute
from harness.scenarios.base import Operator
from harness.scenarios.move import LINES

pytestmark = pytest.mark.slow

LINE_TOLERANCE_MM = 0.5  # documented in docs/boards.md: straight-line tracking tolerance


@pytest.fixture(scope="module")
def move_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("move")
    result = execute(RunSpec("move", seed=0), out)
    assert result.outcome == "completed", result.error
    return out


@pytest.fixture(scope="module")
def frames(move_run) -> list[can.Message]:
    return list(can.LogReader(str(move_run / "trace.log")))


def test_summary_has_the_documented_fields(move_run):
    s = json.loads((move_run / "summary.json").read_text())
    for key in ("scenario", "seed", "faults", "sim_time_s", "wall_time_s", "outcome", "events",
                "metrics"):
        assert key in s
    kinds = {e["kind"] for e in s["events"]}
    assert {"power_on", "relay_open", "nmt_start"} <= kinds
    for e in s["events"]:
        assert {"t", "source", "kind"} <= set(e)


def test_trace_boot_nmt_sync_pdos_heartbeats(frames):
    data = [m for m in frames if not m.is_error_frame]
    ids = [m.arbitration_id for m in data]
    # Every node's boot-up (heartbeat state 0) precedes the PC's NMT Start of all nodes.
    nmt = next(i for i, m in enumerate(data) if m.arbitration_id == cm.NMT_ID)
    assert bytes(data[nmt].data) == bytes([cm.NMT_START, 0])
    booted = {m.arbitration_id - 0x700 for m in data[:nmt]
              if 0x701 <= m.arbitration_id <= 0x705 and bytes(m.data) == b"\x00"}
    assert booted == {1, 2, 3, 4, 5}
    # SYNC each tick; between consecutive SYNCs each node's set-point and status PDOs once.
    # SYNC 1 precedes NMT Start; SYNC 2 brings the first positions, so the PC's first
    # set-points (sent only once a node's position is known) follow SYNC 3.
    sync_idx = [i for i, a in enumerate(ids) if a == cm.SYNC_ID]
    per_cycle = {0x201, 0x202, 0x203, 0x181, 0x182, 0x183, 0x281, 0x282, 0x283,
                 0x184, 0x284, 0x384}
    first = [ids[i] for i in range(sync_idx[1] + 1, sync_idx[2])]
    assert not {0x201, 0x202, 0x203} & set(first)  # no set-point before any position
    for a, b in zip(sync_idx[2:-1], sync_idx[3:], strict=False):
        cycle = [ids[i] for i in range(a + 1, b)]
        for pdo in per_cycle:
            assert cycle.count(pdo) == 1, (hex(pdo), a)
    # Heartbeats of operational nodes, about every 100 ms.
    for node in range(1, 6):
        hb = [m.timestamp for m in data[nmt:] if m.arbitration_id == 0x700 + node]
        assert np.allclose(np.diff(hb).mean(), 0.100, atol=0.002)
        states = {bytes(m.data) for m in data[nmt + 20:] if m.arbitration_id == 0x700 + node}
        assert states == {bytes([cm.STATE_OPERATIONAL])}


def test_sync_period_and_jitter_follow_the_rt_timer_model(frames):
    cfg = SystemConfig()
    t = np.array([m.timestamp for m in frames if m.arbitration_id == cm.SYNC_ID])
    d = np.diff(t)
    nominal = cfg.pc.clock.period_ns / (1 + cfg.pc.clock.ppm * 1e-6) / 1e9  # fast = early
    assert abs(d.mean() - nominal) < 1e-6
    # Latency = min + half-normal(sigma): the difference of two has std sigma*sqrt(2(1-2/pi)).
    sigma = cfg.pc.rt.latency_std_ns / 1e9
    expected = sigma * math.sqrt(2 * (1 - 2 / math.pi))
    assert 0.7 * expected < d.std() < 1.4 * expected


def test_every_frame_decodes_with_the_dbc(frames):
    db = cantools.database.load_string(dbc_text(), "dbc")
    n = 0
    for m in frames:
        if m.is_error_frame:
            continue
        msg = db.get_message_by_frame_id(m.arbitration_id)
        assert msg.length == len(m.data)
        msg.decode(bytes(m.data))
        n += 1
    assert n > 10_000


def _truth(out: Path) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    series: dict[str, list[tuple[float, float]]] = defaultdict(list)
    with open(out / "timeseries.csv") as fh:
        for row in csv.DictReader(fh):
            if row["probe"].startswith("truth."):
                series[row["probe"]].append((float(row["t_s"]), float(row["value"])))
    return {k: (np.array([a for a, _ in v]), np.array([b for _, b in v]))
            for k, v in series.items()}


def test_tip_follows_straight_lines_against_ground_truth(move_run):
    """Recomputed here from timeseries.csv: perpendicular distance by the cross product, over
    windows set by the operator's commands (not by the firmware's verb reports)."""
    s = json.loads((move_run / "summary.json").read_text())
    truth = _truth(move_run)
    t = truth["truth.tip_x_m"][0]
    tip = np.column_stack([truth[f"truth.tip_{c}_m"][1] for c in "xyz"])
    commands = [e for e in s["events"] if e["kind"] == "command"]
    lines = [i for i, e in enumerate(commands) if e["command"] == "MoveLinear"]
    assert len(lines) == len(LINES)
    for k in range(1, len(LINES)):
        t0 = commands[lines[k]]["t"]
        t1 = commands[lines[k] + 1]["t"]
        a, b = np.array(LINES[k - 1][:3]), np.array(LINES[k][:3])
        p = tip[(t >= t0) & (t < t1)]
        u = (b - a) / np.linalg.norm(b - a)
        dev = np.linalg.norm(np.cross(p - a, u), axis=1) * 1e3
        assert dev.max() < LINE_TOLERANCE_MM, (k, dev.max())
        along = (p - a) @ u
        assert along.min() > -1e-3 and along.max() < np.linalg.norm(b - a) + 1e-3
        # It really travelled the segment, from a to b, and stopped there.
        assert np.linalg.norm(p[0] - a) < 1e-3 and np.linalg.norm(p[-1] - b) < 1e-4
    assert not [e for e in s["events"] if e["kind"] in ("acc_fault", "emcy", "fault")]


def _system(**overrides):
    from harness.config import apply_overrides

    return build_system(apply_overrides(SystemConfig(), overrides), seed=1)


def test_no_torque_before_power_on_and_after_relay_opens():
    system = _system()
    env = system.env
    acc = system.accs[0]
    op = Operator(system)
    env.run(until=300_000_000)
    # Before the button: even with the amplifier enabled and a full-scale DAC command written
    # straight into ACC 1's registers, the plant's motors produce no torque: the rail is dead.
    acc.set_amp_enable(0, True)
    acc.write_dac(0, 30000)
    env.run(until=env.now + 2_000_000)
    tr = system.truth()
    assert not tr.power and all(tq == 0.0 for tq in tr.motor_torque)
    acc.set_amp_enable(0, False)
    op.press_power_button()
    op.command(ServoOn())
    env.run(until=env.now + 500_000_000)
    tr = system.truth()
    assert tr.power and abs(tr.motor_torque[2]) > 10.0  # Z servo holds the quill up
    op.press_stop_button()
    env.run(until=env.now + system.cfg.relay.open_delay_ns + 1_000_000)
    tr = system.truth()
    assert not tr.power and all(tq == 0.0 for tq in tr.motor_torque)


def test_pc_cannot_close_the_relay():
    system = _system()
    op = Operator(system)
    # The PC asks to servo on, repeatedly, but nobody presses the button.
    for _ in range(3):
        op.command(ServoOn(timeout_s=0.5))
    system.env.run(until=3_000_000_000)
    kinds = [e.kind for e in system.events.events]
    assert "power_on" not in kinds and not system.relay.contacts_closed
    assert not system.truth().power
    # Nothing on the PC side is wired to the relay (dir, not vars: a board compiled with mypyc
    # has no instance __dict__).
    pc = system.pc
    assert not any(getattr(pc, name, None) is system.relay for name in dir(pc))


class _PortSpy:
    """Stands between a board and its DPM port, overriding some of its methods."""

    def __init__(self, port, **methods):
        self._port = port
        self.__dict__.update(methods)

    def __getattr__(self, name):
        return getattr(self._port, name)


def _run_with_dpm_spies(use_semaphore: bool):
    """Run `move` and record, at the DPM ports, every force block the SP published and every
    block the PC read (ground truth for tearing, independent of the PC's own check)."""
    from firmware import dpm_map as dm
    from harness.run import configure

    spec = RunSpec("move", seed=0, overrides=(("pc.firmware.use_semaphore",
                                               str(use_semaphore).lower()),))
    scenario, cfg = configure(spec)
    system = build_system(cfg, spec.seed)
    sp_port, pc_port = system.sp.dpm, system.pc.dpm
    writes: list[tuple[int, tuple[int, ...]]] = []
    published: set[tuple[int, ...]] = set()
    reads: list[tuple[int, ...]] = []
    sp_write, pc_read = sp_port.write, pc_port.read

    def spy_write(addr, words):
        writes.append((addr, tuple(words)))
        if addr == dm.FORCE_SEQ and len(words) == 1 and len(writes) >= 3:
            (a_end, end), (a_body, body) = writes[-3], writes[-2]
            assert a_end == dm.FORCE_SEQ_END and a_body == dm.FORCE_SEQ + 1
            published.add(tuple(words) + body + end)
        sp_write(addr, words)

    def spy_read(addr, n):
        words = pc_read(addr, n)
        if addr == dm.FORCE_SEQ and n >= dm.FORCE_READ_LEN:
            reads.append(tuple(words[:dm.FORCE_READ_LEN]))
        return words

    system.sp.dpm = _PortSpy(sp_port, write=spy_write)
    system.pc.dpm = _PortSpy(pc_port, read=spy_read)
    proc = system.env.process(scenario.script(Operator(system)))
    system.env.run(until=proc)
    torn_truth = [r for r in reads if r not in published and any(r)]
    reported = [e for e in system.events.events if e.kind == "torn_read"]
    return reads, torn_truth, reported


def test_torn_reads_only_without_the_semaphore_by_ground_truth():
    reads, torn, reported = _run_with_dpm_spies(use_semaphore=True)
    assert len(reads) > 1000 and torn == [] and reported == []
    reads, torn, reported = _run_with_dpm_spies(use_semaphore=False)
    assert len(torn) >= 1  # the PC really got mixed blocks
    assert len(reported) == len(torn)  # and detected every one of them, nothing else
    for block in torn:
        assert block[0] != block[-1]  # the two sequence words disagree


def test_same_seed_same_trace_bytes(move_run, tmp_path):
    again = tmp_path / "again"
    execute(RunSpec("move", seed=0), again)
    assert (again / "trace.log").read_bytes() == (move_run / "trace.log").read_bytes()
    other = tmp_path / "other"
    execute(RunSpec("move", seed=1), other)
    assert (other / "trace.log").read_bytes() != (move_run / "trace.log").read_bytes()


@pytest.mark.parametrize("fmt", ["pcap", "asc", "blf", "csv"])
def test_run_writes_the_trace_in_the_chosen_format(tmp_path, fmt):
    spec = RunSpec("move", seed=0, max_sim_s=0.5)
    execute(spec, tmp_path, trace_formats=(fmt,))
    ref = list(can.LogReader(str(tmp_path / "trace.log")))
    got = list(can.LogReader(str(tmp_path / f"trace.{fmt}")))
    assert len(got) == len(ref) > 100
    for a, b in zip(ref, got, strict=True):
        assert (a.arbitration_id, bytes(a.data), a.is_error_frame) == \
               (b.arbitration_id, bytes(b.data), b.is_error_frame)
        # python-can's ASC reader gives times relative to the measurement start.
        assert abs((a.timestamp - ref[0].timestamp) - (b.timestamp - got[0].timestamp)) < 2e-6


@pytest.mark.skipif(not __import__("shutil").which("tshark"),
                    reason="tshark (Debian package) not installed")
def test_tshark_names_the_canopen_frames_of_a_real_run(tmp_path):
    import subprocess

    execute(RunSpec("move", seed=0, max_sim_s=0.3), tmp_path, trace_formats=("pcap",))
    out = subprocess.run(["tshark", "-r", str(tmp_path / "trace.pcap"), "-d",
                          "can.subdissector,canopen"], capture_output=True, text=True,
                         timeout=120).stdout
    n_log = len(list(can.LogReader(str(tmp_path / "trace.log"))))
    assert len(out.splitlines()) == n_log
    for name in ("NMT", "SYNC", "PDO1 (tx)", "Boot-up"):
        assert name in out, name


@pytest.mark.parametrize("fmt", ["log", "pcap", "asc", "blf", "csv"])
def test_every_trace_format_is_byte_identical_for_the_same_seed(tmp_path, fmt):
    spec = RunSpec("move", seed=3, max_sim_s=0.3)
    execute(spec, tmp_path / "a", trace_formats=(fmt,))
    execute(spec, tmp_path / "b", trace_formats=(fmt,))
    assert (tmp_path / "a" / f"trace.{fmt}").read_bytes() == \
           (tmp_path / "b" / f"trace.{fmt}").read_bytes()
