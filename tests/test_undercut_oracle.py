"""The undercut oracle (a cavity the PC reports done must be cut: plant truth vs the plan)
and the milling faults the firmware now survives."""

from __future__ import annotations

import pytest

from harness.oracles import UNDERCUT_TOL_MM, classify
from harness.run import RunSpec, execute
from tests.test_oracles import _powered_system

CAVITY_M = (0.008, 0.006, 0.005)  # x, y, depth below the bone's top face
SHORT = (("mill.cavity_size_m", ",".join(str(v) for v in CAVITY_M)),
         ("mill.finish_allowance_m", "0"))


def test_undercut_hazard_needs_the_pcs_done_report():
    system, op, tap = _powered_system()
    op.press_stop_button()
    system.env.run(until=900_000_000)
    # Bone left in the plan, but the PC never said the cut was done: no silent result.
    assert classify(system, tap, {}, undercut_mm=5.0) == "completed"
    system.events.add(system.env.now, "PC", "verb_failed", {"verb": "mill", "reason": "x"})
    assert classify(system, tap, {}, undercut_mm=5.0) == "completed"
    system.events.add(system.env.now, "PC", "verb_done", {"verb": "mill"})
    assert classify(system, tap, {}, undercut_mm=0.9 * UNDERCUT_TOL_MM) == "completed"
    metrics: dict = {}
    assert classify(system, tap, metrics, undercut_mm=1.1 * UNDERCUT_TOL_MM) == "hazard"
    assert metrics["hazard"].startswith("silent wrong result")


@pytest.mark.slow
def test_a_tool_broken_before_the_cut_is_a_hazard_not_completed():
    """The burr's head breaks off during the approach: the stub removes nothing, the PC
    (which cannot know) mills the path and reports it done.  Nothing was removed (plant
    truth), so the bone left is the planned cavity's whole depth in the bone: the centre's
    distance to the nearest wall or the floor, min(x/2, y/2, depth) of the box (open top)."""
    r = execute(RunSpec("mill", seed=1, overrides=SHORT,
                        faults=("plant.tool_break@phase=approach+0.5",)))
    assert r.error is None
    assert r.metrics["removal_spheres"] == 0
    expect_mm = min(CAVITY_M[0] / 2, CAVITY_M[1] / 2, CAVITY_M[2]) * 1e3
    assert r.outcome == "hazard"
    assert r.metrics["hazard"].startswith("silent wrong result")
    # The grid samples the cavity at 0.2 mm: its deepest sample is within 0.2 mm of the centre.
    assert r.metrics["undercut_mm"] == pytest.approx(expect_mm, abs=0.2)
    assert any(e["kind"] == "verb_done" and e.get("verb") == "mill" for e in r.events)


@pytest.mark.slow
def test_a_sync_5_ms_late_while_milling_leaves_the_cut_as_fault_free():
    """Every SYNC 5 ms late from 2.5 s into the mill verb on (it then comes after the
    set-point meant for the SYNC after it): the true force stays within MaxForce and the
    cavity is cut as planned (plant truth).  Before the ACC's fix its servo went unstable
    and drove the burr into the bone above 100 N (a hazard)."""
    r = execute(RunSpec("mill", seed=0, overrides=SHORT,
                        faults=("can.delay:can_id=0x080,delay_us=5000@phase=mill+2.5",)))
    assert r.error is None
    m = r.metrics
    assert r.outcome == "completed", m.get("hazard")
    assert m["peak_force_n"] <= m["max_force_n"]
    assert m["overcut_mm"] < 0.5 and m["undercut_mm"] < UNDERCUT_TOL_MM
