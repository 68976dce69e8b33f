"""`robodoc-emu bench`: the shape of its figures (never their values: no wall time is asserted)."""

from __future__ import annotations

import json
import math

import pytest

from emulator.config import SystemConfig
from harness.bench import design_schedule, run_bare_simpy, scenario_entry
from harness.cli import main


def test_design_schedule_is_the_configured_board_instants() -> None:
    """Each ACC's timer, the SP's A/D edge and conversion end, the PC's timer and frame
    release at their configured periods, and two bus instants per frame."""
    cfg = SystemConfig()
    periods = design_schedule(cfg, 500.0)
    assert periods[:3] == [a.clock.period_ns for a in cfg.acc]
    assert periods[3:5] == [cfg.sp.clock.period_ns] * 2
    assert periods[5:7] == [cfg.pc.clock.period_ns] * 2
    assert periods[7] == 1_000_000  # 1000 bus instants per second
    assert len(design_schedule(cfg, 0.0)) == 7  # no frames: no bus process


def test_bare_simpy_runs_the_schedule_it_is_given() -> None:
    """Bare SimPy schedules one event per period per process (plus each process's start)."""
    out = run_bare_simpy(0.1, [1_000_000, 10_000_000])
    assert out["processes"] == 2
    assert abs(out["events"] - (100 + 10 + 2 * 2)) <= 2


def test_efficiency_rewards_less_work_not_more_events() -> None:
    """Two systems doing the same simulated time in the same wall time, one spending twice
    the SimPy events on it: the same efficiency (bare SimPy's wall time over the system's on
    the design's schedule), while the event-rate ratio would favour the wasteful one."""
    bare = [{"sim_s": 10.0, "wall_s": 0.5, "cpu_s": 0.5, "events": 50_000}]
    lean = [{"sim_s": 10.0, "wall_s": 5.0, "cpu_s": 4.0, "events": 50_000, "frames": 10}]
    wasteful = [dict(lean[0], events=100_000)]
    a, b = scenario_entry(lean, bare), scenario_entry(wasteful, bare)
    assert a["efficiency"] == b["efficiency"] == pytest.approx(0.1)
    assert a["efficiency_cpu"] == pytest.approx(0.125)
    assert b["efficiency_events"] == pytest.approx(2 * a["efficiency_events"])


@pytest.mark.slow
def test_bench_quick_prints_the_scenario_entry(capsys) -> None:
    """--quick --repeat 1 prints scenarios.move with its figures, consistent with each
    other."""
    assert main(["bench", "--quick", "--repeat", "1"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out["scenarios"]) == {"move"}
    move = out["scenarios"]["move"]
    assert {"sim_s", "wall_s", "cpu_s", "rtf", "events_per_s", "baseline_events_per_s",
            "efficiency", "efficiency_cpu", "efficiency_events"} <= set(move)
    assert move["sim_s"] > 0.0
    assert math.isclose(move["rtf"], move["sim_s"] / move["wall_s"])
    assert math.isclose(move["efficiency"], move["baseline_wall_s"] / move["wall_s"])
    assert math.isclose(move["efficiency_events"],
                        move["events_per_s"] / move["baseline_events_per_s"])
    assert out["system_vs_bare_event_rate"] == move["efficiency_events"]
    assert out["compiled_kernel"] in {"numba", "python", "mypyc"}
    import firmware.acc  # compiled in a wheel build, the source in an editable install

    assert ("firmware.acc" in out["compiled_modules"]) == firmware.acc.__file__.endswith(".so")


def test_bench_refuses_an_unknown_scenario(capsys) -> None:
    """One line naming the bad value, exit code 2."""
    assert main(["bench", "--scenario", "nosuch"]) == 2
    err = capsys.readouterr().err
    assert "--scenario nosuch" in err and len(err.strip().splitlines()) == 1
