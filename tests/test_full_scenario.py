"""The full procedure end to end on femur poses drawn at random: pins, registration from the
pins found, calibration check, tool change, milling with that registration (slow).

Judged by the plant's ground truth: the cavity against the plan in the true femur, the pins
against the true seats, the registration against the true pose."""

from __future__ import annotations

import numpy as np
import pytest

from harness.run import RunSpec, execute
from harness.scenarios import REGISTRY
from harness.scenarios.full import FullScenario
from harness.scenarios.steps import power_up, shut_down

SMALL = ("mill.cavity_size_m", "0.010,0.008,0.007")  # same physics, a shorter path


def random_pose(rng: np.random.Generator) -> tuple[float, ...]:
    """A femur fixed somewhere else on the base: +-2 cm, +-1 cm in height, turned up to
    +-0.25 rad about the vertical and leaning up to +-0.05 rad."""
    return (0.56 + rng.uniform(-0.02, 0.02), rng.uniform(-0.02, 0.02),
            0.10 + rng.uniform(-0.01, 0.01), rng.uniform(-0.05, 0.05),
            rng.uniform(-0.05, 0.05), rng.uniform(-0.25, 0.25))


# One pose per suite run (each run takes about 3 minutes of a core): the suite's time budget.
# The closing notes quote further poses run by hand with this test's `random_pose`.
POSES = [random_pose(g) for g in np.random.default_rng(2026).spawn(1)]


@pytest.mark.slow
@pytest.mark.parametrize("k", range(len(POSES)))
def test_full_procedure_mills_the_planned_cavity_in_a_randomly_placed_femur(k, tmp_path):
    pose = POSES[k]
    spec = RunSpec("full", seed=11 + k, overrides=(
        SMALL, ("plant.femur.pose", ",".join(repr(v) for v in pose))))
    r = execute(spec, tmp_path, plot=(k == 0))
    assert r.outcome == "completed", (r.outcome, r.error)
    m = r.metrics
    kinds = [e["kind"] for e in r.events]
    assert kinds.count("pin_found") == 3, m.get("failures")
    marked = [e["name"] for e in r.events if e["kind"] == "phase"]
    assert set(marked) <= set(FullScenario.phases), set(marked) - set(FullScenario.phases)
    # Order of the procedure: pins, registration, check, tool change, milling.
    assert (kinds.index("registered") < kinds.index("tool_mounted")
            < kinds.index("tool_changed") < kinds.index("mill_plan"))
    # The mill verb was given no pose: it placed the path by the PC's registration.
    mill_cmd = next(e for e in r.events if e["kind"] == "command"
                    and e.get("command") == "MillCavity")
    assert "ct_pose=None" in mill_cmd["args"]
    assert m["calibration_check_mm"] <= 0.1  # the tool model is right: the check passes
    assert max(m["pin_errors_mm"]) < 0.3 and m["tre_mm"] < 0.3
    assert m["peak_force_n"] <= m["max_force_n"]
    assert m["cavity_rms_mm"] <= 0.5 and m["undercut_mm"] < 1.0, m
    if k == 0:
        for name in ("mill_path.png", "cavity_deviation.png", "pin_errors.png", "plan.json"):
            assert (tmp_path / name).stat().st_size > 500
    assert m["overcut_mm"] <= 0.5, m  # the target, against the plan in the true femur


class _CheckOnly(FullScenario):
    """The procedure's calibration check alone, on a powered robot with the ball probe."""

    name = "calibration-check-only"

    def script(self, op):
        yield from power_up(op)
        ok = yield from self.calibration_check(op)
        op.phase(f"check_{'ok' if ok else 'refused'}")
        yield from shut_down(op, retreat=False)


@pytest.mark.slow
@pytest.mark.parametrize("error_m", [0.0, 0.0006])
def test_calibration_check_passes_the_right_tool_and_stops_a_mount_error(error_m, monkeypatch):
    """A ball probe mounted 0.6 mm off across the tool, in a direction drawn at random,
    moves a touch tilted by p towards it by about e cos(phi) sin(p) from the level one
    (phi its angle from the tilt's yaw): the check, two tilts at yaws 90 degrees apart, sees
    at least 0.6 sin(0.35) / sqrt(2) = 0.14 mm > 0.1 mm and stops the procedure; the
    right tool passes."""
    monkeypatch.setitem(REGISTRY, _CheckOnly.name, _CheckOnly)
    phi = np.random.default_rng(41).uniform(0.0, 2 * np.pi)
    err = (error_m * np.cos(phi), error_m * np.sin(phi), 0.0)
    r = execute(RunSpec(_CheckOnly.name, seed=5, overrides=(
        ("plant.errors.tool_offset_m", ",".join(repr(float(v)) for v in err)),)))
    assert r.outcome == "completed", (r.outcome, r.error)
    spread_mm = r.metrics["calibration_check_mm"]
    phases = [e["name"] for e in r.events if e["kind"] == "phase"]
    # The heights the tilts should see, from the geometry (tool frame x along the tilt at
    # yaw 0, y at yaw pi/2): the larger of the two projections times sin(pitch).
    expect_mm = error_m * 1e3 * np.sin(0.35) * max(abs(np.cos(phi)), abs(np.sin(phi)))
    if error_m == 0.0:
        assert spread_mm <= 0.02 and "check_ok" in phases, (spread_mm, phases)
    else:
        assert spread_mm > 0.1 and "check_refused" in phases, (spread_mm, phases)
        assert abs(spread_mm - expect_mm) < 0.25 * expect_mm, (spread_mm, expect_mm)
