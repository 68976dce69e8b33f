"""The fault catalog: specs, triggers and each fault's effect on the hardware, checked against
the plant's truth, the wire or an independent computation."""

from __future__ import annotations

import math

import pytest

from emulator.config import SystemConfig
from emulator.system import AXIS_INDEX, build_system
from firmware import canmatrix as cm
from harness.errors import UsageError
from harness.faults import all_faults
from harness.faults.inject import Injector
from harness.faults.spec import parse_spec
from harness.run import RunSpec, execute
from harness.scenarios.base import Operator
from tests.test_cli import run_cli


def _system(*specs: str, seed: int = 0):
    system = build_system(SystemConfig(), seed)
    inj = Injector(system, tuple(parse_spec(s) for s in specs))
    return system, inj


def test_every_fault_is_documented_and_its_defaults_parse_back():
    for name, cls in all_faults().items():
        assert cls.summary and cls.__doc__, name
        for p in cls.params():
            assert p.doc, f"{name}.{p.name}"
        spec = parse_spec(f"{name}@t=1")
        assert parse_spec(spec.text()) == spec


@pytest.mark.parametrize("text", [
    "encoder.offset:axis=z,which=redundant,counts=400@phase=lines+0.5,for=2",
    "can.drop:can_id=0x181,probability=0.25@frame=0x080#10",
    "relay.welded@3.5",
    "adc.noise:std_v=0.1",
])
def test_spec_text_round_trips(text):
    spec = parse_spec(text)
    assert parse_spec(spec.text()) == spec


@pytest.mark.parametrize("spec,needle", [
    ("no.such", "unknown fault 'no.such'"),
    ("encoder.offset:axle=z", "no parameter 'axle'"),
    ("encoder.offset:axis=q", "encoder.offset.axis"),
    ("encoder.offset:counts=many", "encoder.offset.counts"),
    ("can.drop:probability=2", "probability"),
    ("adc.offset:channel=9", "channel"),
    ("relay.welded@when=3", "unknown trigger 'when'"),
    ("relay.welded@t=-1", "trigger t"),
    ("relay.welded@frame=0x900", "11-bit"),
    ("relay.welded@t=1,for=0", "trigger for"),
    ("relay.welded@t=1,until=2", "trigger option"),
    ("relay.welded@phase=milling", "no phase 'milling'"),
    ("relay.welded@t=500", "after the end"),
    ("encoder.offset:counts", "param=value"),
])
def test_bad_fault_spec_is_one_line_exit_2(capsys, tmp_path, spec, needle):
    rc, out, err = run_cli(capsys, "run", "move", "--out", str(tmp_path), "--fault", spec)
    assert rc == 2, err
    assert needle in err and "Traceback" not in err + out
    assert len(err.strip().splitlines()) == 1


def test_full_refuses_a_phase_it_never_marks(capsys, tmp_path):
    """The full procedure declares its phases: a misspelt trigger phase is refused before
    the run (it would otherwise never fire)."""
    rc, out, err = run_cli(capsys, "run", "full", "--out", str(tmp_path), "--fault",
                           "relay.welded@phase=pin2_seet+1")
    assert rc == 2 and "no phase 'pin2_seet'" in err and "pin2_seat" in err, err
    assert len(err.strip().splitlines()) == 1


def test_time_trigger_and_duration_bound_the_activity():
    system, inj = _system("relay.welded@t=0.2,for=0.1")
    system.run(400_000_000)
    rec = inj.records[0]
    assert rec.injected_ns == 200_000_000 and rec.cleared_ns == 300_000_000
    assert not system.relay.welded  # taken away again
    kinds = [(e.kind, e.t_ns) for e in system.events.events if e.source == "faults"]
    assert kinds == [("fault_injected", 200_000_000), ("fault_cleared", 300_000_000)]


def test_frame_trigger_fires_at_the_end_of_the_nth_frame():
    system, inj = _system(f"relay.welded@frame=0x{cm.SYNC_ID:03X}#7")
    syncs: list[int] = []
    system.bus.add_listener(lambda m: syncs.append(m.timestamp_ns)
                            if not m.is_error_frame and m.arbitration_id == cm.SYNC_ID else None)
    system.run(300_000_000)
    assert inj.records[0].injected_ns == syncs[6] - system.cfg.bus.epoch_ns


def test_phase_trigger_waits_for_the_phase_plus_its_delay():
    system, inj = _system("relay.welded@phase=lines+0.25")
    op = Operator(system)
    system.run(50_000_000)
    op.phase("lines")
    t_phase = system.env.now
    system.run(400_000_000)
    assert inj.records[0].injected_ns == t_phase + 250_000_000


def test_primary_encoder_offset_reads_truth_plus_the_offset():
    system, _ = _system("encoder.offset:axis=z,counts=1234@t=0.1")
    acc, ch = system.accs[1], 0  # ACC2 channel 0 drives Z
    assert cm.ACC_CHANNELS[cm.NODE_ACC2][0][0] == "z"
    system.run(50_000_000)
    assert acc.read_encoder(ch) == system.plant.motor_encoder_counts(AXIS_INDEX["z"])
    system.run(150_000_000)
    assert acc.read_encoder(ch) == system.plant.motor_encoder_counts(AXIS_INDEX["z"]) + 1234


def test_redundant_encoder_stuck_freezes_while_the_shaft_moves():
    system, _ = _system("encoder.stuck:axis=theta1,which=redundant@t=0.1")
    system.run(120_000_000)
    sp = system.sp
    first = sp.read_redundant_encoder(0)
    system.plant_clock.sync().reset_state((0.3, math.pi / 2, 0.45, 0.0, 0.0))
    system.run(150_000_000)
    assert system.plant.output_encoder_counts(0) != first
    assert sp.read_redundant_encoder(0) == first


def test_dac_offset_shifts_the_amplifier_input_by_its_volts():
    system, _ = _system("dac.offset:axis=theta2,offset_v=1.5@t=0")
    system.run(1_000_000)
    acc = system.accs[0]
    acc.write_dac(1, 1000)
    vpc = acc.hw.dac_volts / ((1 << (acc.hw.dac_bits - 1)) - 1)
    assert acc.dac_counts[1] == 1000 + round(1.5 / vpc)
    # What reached the amplifier input, as the drive latched it (a spy on the plant's method
    # would miss the call where the board and the plant are compiled: mypyc calls it natively).
    latched = system.plant._drives._requested[AXIS_INDEX["theta2"]]
    assert latched == pytest.approx((1000 + round(1.5 / vpc)) * vpc)


def test_adc_offset_shifts_the_counts_by_the_converters_gain():
    cfg = SystemConfig()
    clean, faulty = [], []
    for spec, sink in (("adc.offset:channel=4,offset_v=0.0@t=0", clean),
                       ("adc.offset:channel=4,offset_v=0.75@t=0", faulty)):
        system = build_system(cfg, 0)
        Injector(system, (parse_spec(spec),))
        system.sp.count_faults.append(lambda c, sink=sink: sink.append(tuple(c)) or c)
        system.run(30_000_000)
    counts_per_volt = (1 << (cfg.sp.adc.bits - 1)) / cfg.sp.adc.range_v
    for a, b in zip(clean, faulty, strict=True):
        assert b[4] - a[4] == pytest.approx(0.75 * counts_per_volt, abs=1)
        assert a[:4] + a[5:] == b[:4] + b[5:]


def test_dropped_frames_never_reach_the_wire():
    system, _ = _system("can.drop:sender=SP@t=0.3")
    seen: list[tuple[int, int]] = []
    system.bus.add_listener(lambda m: seen.append((m.timestamp_ns - system.cfg.bus.epoch_ns,
                                                   m.arbitration_id)))
    system.run(600_000_000)
    sp_ids = {cm.HEARTBEAT_BASE + cm.NODE_SP, cm.message("SP_STATUS").frame_id}
    assert any(i in sp_ids for t, i in seen if t < 300_000_000)
    assert not any(i in sp_ids for t, i in seen if t > 300_000_000)


def test_bus_off_fault_drives_the_node_bus_off_and_the_network_notices():
    system, inj = _system("can.bus_off:node=ACC3@t=0.2")
    states: list[tuple[str, int]] = []
    system.accs[2].ctrl.on_state_change = lambda old, new, t: states.append((new, t))
    system.run(1_500_000_000)
    assert [s for s, _ in states][:2] == ["error_passive", "bus_off"]
    assert all(t > 200_000_000 for _, t in states)
    # ACC3's silence is what the PC notices (its heartbeat), and it names ACC3.
    assert inj.records[0].detected_by == "PC.heartbeat_lost"


def test_a_halted_board_is_detected_by_its_lost_heartbeat():
    system, inj = _system("board.halt:board=ACC2@t=0.4")
    system.run(1_500_000_000)
    rec = inj.records[0]
    lost = [e for e in system.events.events if e.kind == "heartbeat_lost"
            and e.details.get("node") == cm.NODE_ACC2]
    assert lost and rec.detected_ns == lost[0].t_ns
    assert rec.latency_s == pytest.approx((lost[0].t_ns - 400_000_000) / 1e9)


def test_clock_drift_bends_the_tick_train_without_a_jump():
    system, _ = _system("clock.drift:board=ACC1,ppm=2000@t=0.3")
    ticks: list[int] = []
    system.accs[0].tick_hooks.append(lambda: ticks.append(system.env.now))
    system.run(600_000_000)
    gaps = [b - a for a, b in zip(ticks, ticks[1:], strict=False)]
    before = [g for t, g in zip(ticks, gaps, strict=False) if t < 290_000_000]
    after = [g for t, g in zip(ticks, gaps, strict=False) if t > 310_000_000]
    rate0 = 1 + 20e-6  # ACC1's crystal: +20 ppm by default
    assert sum(before) / len(before) == pytest.approx(1e6 / rate0, abs=1)
    assert sum(after) / len(after) == pytest.approx(1e6 / (rate0 + 2000e-6), abs=1)
    assert max(gaps) - min(gaps) <= 1e6 * 2100e-6 + 2  # no jump at the change


def test_same_faults_and_seed_give_the_same_trace(tmp_path):
    spec = RunSpec("jog", 3, (), ("adc.noise:channel=2,std_v=0.3@phase=jog_out",
                                  "can.bit_error:sender=ACC1,probability=0.3@t=0.4"))
    a, b = tmp_path / "a", tmp_path / "b"
    execute(spec, a, timeseries=False)
    execute(spec, b, timeseries=False)
    assert (a / "trace.log").read_bytes() == (b / "trace.log").read_bytes()


def test_summary_records_faults_as_injected_and_detected(tmp_path):
    import json

    result = execute(RunSpec("jog", 0, (), ("encoder.offset:counts=3000@phase=jog_out+0.3",)),
                     tmp_path, timeseries=False)
    s = json.loads((tmp_path / "summary.json").read_text())
    (f,) = s["faults"]
    phase = next(e["t"] for e in s["events"] if e["kind"] == "phase" and e["name"] == "jog_out")
    assert f["injected_at_s"] == pytest.approx(phase + 0.3, abs=1e-9)
    kinds = [e["kind"] for e in s["events"] if e["source"] == "faults"]
    assert kinds[:2] == ["fault_injected", "fault_detected"]
    det = next(e for e in s["events"] if e["kind"] == "fault_detected")
    assert det["t"] == f["detected_at_s"] and f["detection_latency_s"] > 0
    # The event it names is a real safety event of the firmware, at that instant.
    src, kind = f["detected_by"].split(".")
    assert any(e["source"] == src and e["kind"] == kind and e["t"] == det["t"]
               for e in s["events"])
    assert result.outcome != "completed"


def test_unknown_fault_type_in_python_api_is_a_usage_error():
    with pytest.raises(UsageError, match="unknown fault"):
        parse_spec("board.explode")
