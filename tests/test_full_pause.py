"""A force pause in a non-milling step of the full procedure ends in a classified run, never in
a script waiting until max_sim_s: the surgeon's kind-1 recovery when the obstacle can be taken
away, the step given up and the robot powered down when the pause comes back.

The full procedure's own script (`FullScenario.script`: power up, its steps with the pause
recovery, shut down) runs with a short procedure in place of the whole one: the ball probe's
straight line across a soft retractor blade (the `obstacle` scenario's geometry), or the
procedure's own tool change where the example campaign's blade stands and the cutter's
approach; about 15 s of simulated time instead of two minutes each.  Judged by the plant's
truth (the true tip at the end of the recovered motion) and the wires (the oracles' outcome).
"""

from __future__ import annotations

import numpy as np

from harness.run import RunSpec, execute
from harness.scenarios import REGISTRY
from harness.scenarios.full import FullScenario
from harness.scenarios.steps import move_to
from plant.workspace import retractor

YAW = 1.70
ABOVE = (0.56, 0.06, 0.18, YAW, 0.0)
START = (0.56, 0.06, 0.13, YAW, 0.0)
END = (0.56, -0.06, 0.13, YAW, 0.0)
BLADE = (0.56, 0.0, 0.13)  # the blade stands across the line at its middle
# A blade that a fault leaves in the work cell as the robot powers up (the surgeon can take
# it away: it is not part of the set-up).
LEFT_BLADE = f"plant.obstacle:x_m={BLADE[0]},y_m={BLADE[1]},z_m={BLADE[2]}@phase=power_on"
MAX_SIM_S = 40.0  # the old script sat in a 60 s wait for a queued move: this ran out first


def _true_tip_error_mm(system, t_ns, target_m):
    """The plant's true tool tip at its first sample at or after `t_ns` (the last one if none),
    its distance from `target_m` in mm."""
    t, _ = system.probes.series("truth.tip_x_m")
    i = min(int(np.searchsorted(t, t_ns)), len(t) - 1)
    tip = [system.probes.series(f"truth.tip_{c}_m")[1][i] for c in "xyz"]
    return float(np.linalg.norm(np.subtract(tip, target_m)) * 1e3)


class _Line(FullScenario):
    """The full procedure's script with one step: the probe's line across the blade."""

    name = "full-line"

    def procedure(self, op):
        yield from move_to(op, ABOVE, 0.1)
        yield from move_to(op, START, 0.1)
        yield from move_to(op, END, 0.02)
        return True  # the tool is clear in the air: no retreat

    def metrics(self, system):
        out = super().metrics(system)
        done = [e.t_ns for e in system.events.events
                if e.kind == "recovery_done" and e.source == "PC"]
        if done:  # the true tip where the recovered line ended
            out["line_end_error_mm"] = _true_tip_error_mm(system, done[0], END[:3])
        return out


class _LineFixedBlade(_Line):
    """The same line with a blade set up on purpose (the surgeon does not take it away)."""

    name = "full-line-fixed-blade"

    def procedure(self, op):
        op.place(retractor("fixed_blade", BLADE))
        return (yield from super().procedure(op))


# The example campaign's obstacle (examples/campaigns/all-faults.toml) and where its cut path
# starts; the calibration check leaves the probe above the post, at CHECKED.
CAMPAIGN_BLADE = "plant.obstacle:x_m=0.559,y_m=0.0,z_m=0.12@phase=power_on"
PATH_START = (0.561, 0.0, 0.105)
CHECKED = (0.45, -0.25, 0.1535, np.pi / 2, 0.0)


class _ToolChange(_Line):
    """The procedure's tool change (`FullScenario.tool_change`) 30 mm above the cut path's
    start where the campaign's blade stands, then the cutter's approach to the start."""

    name = "full-tool-change"

    def procedure(self, op):
        yield from move_to(op, CHECKED, 0.1)
        above = (PATH_START[0], PATH_START[1], PATH_START[2] + 0.03)
        assert (yield from self.tool_change(op, above))
        op.phase("approach")
        yield from move_to(op, (*PATH_START, np.pi / 2, 0.0), 0.1)
        self.approached_ns = op.env.now
        return True

    def metrics(self, system):
        out = super().metrics(system)
        if hasattr(self, "approached_ns"):  # the true tip where the approach ended
            out["approach_error_mm"] = _true_tip_error_mm(system, self.approached_ns,
                                                          PATH_START)
        return out


def _run(monkeypatch, cls, faults=()):
    monkeypatch.setitem(REGISTRY, cls.name, cls)
    return execute(RunSpec(cls.name, faults=faults, max_sim_s=MAX_SIM_S))


def _kinds(r, source="PC"):
    return [e["kind"] for e in r.events if e["source"] == source]


def test_a_pause_on_an_obstacle_left_in_the_way_is_recovered_and_the_step_finished(
        monkeypatch):
    r = _run(monkeypatch, _Line, (LEFT_BLADE,))
    assert r.outcome == "paused_recovered", (r.outcome, r.error, r.metrics.get("hazard"))
    assert "scenario_stalled" not in r.metrics
    assert _kinds(r).count("pause") == 1
    removed = [e["name"] for e in r.events if e["kind"] == "remove"]
    assert removed == ["fault_obstacle"]  # the surgeon took the blade away
    assert "recovery_done" in _kinds(r)
    assert r.metrics["line_end_error_mm"] < 0.5, r.metrics  # the line went on to its end
    assert r.metrics["failures"] == []
    phases = [e["name"] for e in r.events if e["kind"] == "phase"]
    assert phases[-2:] == ["home", "power_off"]


def test_a_pause_that_comes_back_gives_the_step_up_and_powers_the_robot_down(monkeypatch):
    r = _run(monkeypatch, _LineFixedBlade)
    assert r.outcome == "paused_recovered", (r.outcome, r.error, r.metrics.get("hazard"))
    assert "scenario_stalled" not in r.metrics
    # paused on the blade, recovered back into it, paused again: the step given up
    assert _kinds(r).count("pause") == 2
    assert "recovery_done" not in _kinds(r)
    assert any(f.startswith("step_abandoned: MoveLinear") for f in r.metrics["failures"])
    phases = [e["name"] for e in r.events if e["kind"] == "phase"]
    assert phases[-3:] == ["retreat", "home", "power_off"]  # the pause cleared: moved away
    assert "relay_open" in _kinds(r, "relay") and "safe_stop_at_s" not in r.metrics


def test_the_campaigns_approach_paused_as_it_is_picked_up_is_typed_again_and_finished(
        monkeypatch):
    """The example campaign's two harness_errors: the probe stops against the blade at the
    tool-change pose (below the pause threshold), the wider cutter mounted there presses it
    past it, and the pause comes in the tick the PC picks up the approach move: the PC drops
    the move (it would wait in the queue for the servo state, holding every command behind
    it); the surgeon takes the blade away, clears the pause and types the approach again."""
    r = _run(monkeypatch, _ToolChange, (CAMPAIGN_BLADE,))
    assert r.outcome == "paused_recovered", (r.outcome, r.error, r.metrics.get("hazard"))
    pauses = [e for e in r.events if e["kind"] == "pause" and e["source"] == "PC"]
    assert [p["flushed"] for p in pauses] == [1]  # the approach never started before it
    commands = [e["command"] for e in r.events if e["kind"] == "command"]
    assert commands.count("ClearPause") == 1 and "Recover" not in commands
    assert r.metrics["approach_error_mm"] < 0.5, r.metrics  # the cutter at the path's start
    assert r.metrics["failures"] == []
