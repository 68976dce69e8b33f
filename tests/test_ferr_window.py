"""The ACC's commissioned following-error windows (docs/firmware.md, "Following-error window"):
a DAC stuck while milling trips them before the burr leaves the planned path, judged from the
plant's truth (the swept removal against the planned cavity)."""

from __future__ import annotations

import pytest

from harness.oracles import OVERCUT_TOL_MM
from harness.run import RunSpec, execute

# The example campaign's milling configuration (docs/oracles.md, the dac.stuck row).
MILL = (("mill.cavity_size_m", "0.008,0.006,0.005"), ("mill.finish_allowance_m", "0"))


@pytest.mark.slow
@pytest.mark.parametrize("axis", ["theta1", "theta2", "z"])
def test_stuck_dac_while_milling_trips_before_the_burr_leaves_the_path(axis: str) -> None:
    """With the drawing's windows (20 mrad, 20 mrad, 3 mm) the burr left the cavity by 8.4,
    7.0 and 2.7 mm before the ACC tripped; the commissioned ones trip within the 1 mm the
    oracles allow."""
    res = execute(RunSpec("mill", 0, MILL, (f"dac.stuck:axis={axis}@phase=mill+4",), 200.0))
    trips = [e for e in res.events if e["kind"] == "acc_fault"]
    assert trips and trips[0]["axis"] == axis and trips[0]["fault"] == "following_error"
    overcut_mm = res.metrics["overcut_mm"]  # plant truth: removal outside the planned cavity
    assert overcut_mm < OVERCUT_TOL_MM, overcut_mm
    assert res.outcome == "safe_stop", (res.outcome, res.metrics.get("hazard"))
