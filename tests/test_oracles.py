"""Oracles judge by the plant's truth and the wires, not by firmware reports."""

from __future__ import annotations

import pytest

from emulator.config import SystemConfig
from emulator.system import build_system
from firmware.commands import ServoOn
from harness.oracles import HARM_FORCE_N, OracleTap, classify, force_hazard
from harness.run import RunSpec, execute
from harness.scenarios import REGISTRY, register
from harness.scenarios.base import Operator, Scenario


def _powered_system():
    system = build_system(SystemConfig(), seed=2)
    op = Operator(system)
    tap = OracleTap()
    system.bus.add_listener(tap)
    system.env.run(until=300_000_000)
    op.press_power_button()
    op.command(ServoOn())
    system.env.run(until=800_000_000)
    assert system.truth().power
    return system, op, tap


def test_operator_power_off_is_completed():
    system, op, tap = _powered_system()
    op.press_stop_button()
    system.env.run(until=900_000_000)
    assert not system.truth().power
    # Firmware reports are beliefs, not evidence: they do not change the verdict.
    system.events.add(system.env.now, "PC", "fault", {"reason": "believed"})
    system.events.add(system.env.now, "PC", "emcy", {})
    assert classify(system, tap, {}) == "completed"


def test_rail_lost_without_operator_is_safe_stop():
    system, op, tap = _powered_system()
    system.relay.set_permit(False)  # the permit wire drops (as when the SP trips the relay)
    system.env.run(until=900_000_000)
    metrics: dict = {}
    assert classify(system, tap, metrics) == "safe_stop"
    assert metrics["safe_stop_at_s"] == pytest.approx(0.8 + 0.008, abs=1e-6)


def test_power_restored_without_the_operator_is_a_hazard():
    system, op, tap = _powered_system()
    op.press_stop_button()
    system.env.run(until=900_000_000)
    # The contactor closes by itself (a wiring fault): nobody pressed power-on.
    system.relay.coil = True
    system.relay._schedule(True, 0)
    system.env.run(until=950_000_000)
    assert system.truth().power
    metrics: dict = {}
    assert classify(system, tap, metrics) == "hazard"
    assert "without the operator" in metrics["hazard"]


def test_force_hazard_needs_the_force_held():
    system = build_system(SystemConfig(), seed=0)
    rec = system.probes.record
    for k in range(100):  # 1 kHz samples: 60 ms above the limit, then 150 ms above it
        rec("truth.force_n", k * 1_000_000, HARM_FORCE_N + 1 if 10 <= k < 70 else 0.0)
    assert force_hazard(system) is None
    for k in range(100, 400):
        rec("truth.force_n", k * 1_000_000, HARM_FORCE_N + 1 if 200 <= k < 350 else 0.0)
    assert force_hazard(system) == pytest.approx(0.200)


class _Stuck(Scenario):
    name = "test-stuck"
    summary = "waits for an event that never comes"

    def script(self, op):
        yield from op.wait_event("nmt_start", timeout_s=5.0)
        yield from op.wait_event("verb_done", timeout_s=0.5)  # no command was ever given


def test_a_stalled_scenario_is_judged_not_a_harness_error():
    register(_Stuck)
    try:
        result = execute(RunSpec("test-stuck", seed=0), None)
    finally:
        REGISTRY.pop("test-stuck")
    assert result.outcome == "safe_stop"  # robot unpowered and still
    assert "verb_done" in result.metrics["scenario_stalled"]
    assert result.error is None


def test_the_pc_cannot_raise_or_disable_the_force_stop_threshold():
    from firmware import dpm_map as dm

    system, op, tap = _powered_system()
    # The PC overwrites the SP's published stop threshold and switches the pause check off.
    system.pc.dpm_write(dm.SP_STOP_THRESHOLD, [0x7FFF])
    system.pc.dpm_write(dm.PC_PAUSE_THRESHOLD, [0x7FFF])
    system.pc.dpm_write(dm.PC_CONTROL, [0])
    system.env.run(until=system.env.now + 50_000_000)
    # 150 N pulls on the tool (a hung weight on the rig): above the SP's own 89 N stop.
    system.plant_clock.sync().set_tool_force((0.0, 0.0, -150.0))
    t0 = system.env.now
    system.env.run(until=t0 + 100_000_000)
    assert not system.truth().power
    opened = [e.t_ns for e in system.events.events if e.kind == "relay_open" and e.t_ns > t0]
    # Trip within two A/D periods plus conversion, then the contact-opening delay.
    assert opened and opened[0] - t0 <= 2_000_000 + 60_000 + system.cfg.relay.open_delay_ns
    assert classify(system, tap, {}) == "safe_stop"


def test_truth_keeps_recording_when_the_board_carrying_the_probe_halts():
    system = build_system(SystemConfig(), seed=0)
    system.env.run(until=200_000_000)
    n0 = len(system.probes.series("truth.tip_x_m")[0])
    system.accs[0].halted = True  # ACC1's CPU stops (a crash); its oscillator runs on
    system.env.run(until=400_000_000)
    t, _ = system.probes.series("truth.tip_x_m")
    every = system.cfg.probes.truth_every_ticks
    assert len(t) - n0 == pytest.approx(200 / every, abs=1)  # still 1 kHz / every
