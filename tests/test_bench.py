"""`robodoc-emu bench`: the shape of its figures (never their values: no wall time is asserted)."""

from __future__ import annotations

import json
import math

import pytest

from harness.cli import main


@pytest.mark.slow
def test_bench_quick_prints_the_scenario_entry(capsys) -> None:
    """--quick --repeat 1 prints scenarios.move with its six figures, consistent with the
    system and bare-SimPy sections they come from."""
    assert main(["bench", "--quick", "--repeat", "1"]) == 0
    out = json.loads(capsys.readouterr().out)
    move = out["scenarios"]["move"]
    assert set(move) == {"sim_s", "wall_s", "rtf", "events_per_s", "baseline_events_per_s",
                         "efficiency"}
    system, bare = out["system"], out["bare_simpy"]
    assert move["sim_s"] == system["sim_s"] > 0.0
    assert math.isclose(move["rtf"], system["sim_s"] / move["wall_s"])
    assert move["events_per_s"] == system["events_per_wall_s_median"]
    assert move["baseline_events_per_s"] == bare["events_per_wall_s_median"]
    assert math.isclose(move["efficiency"], move["events_per_s"] / move["baseline_events_per_s"])
    assert out["system_vs_bare_event_rate"] == move["efficiency"]
    assert system["events"] > 0 and bare["events"] > 0
