"""The `full` procedure skeleton end to end: tool change, finishing pass, summary."""

from __future__ import annotations

import numpy as np
import pytest

from harness.run import RunSpec, execute

SMALL = ("mill.cavity_size_m", "0.010,0.008,0.007")
MOUNT_ERROR = (4e-4, -3e-4, 0.0)  # true tool holder error: both tools sit off by this


@pytest.mark.slow
def test_full_changes_the_tool_and_mills_the_cavity(tmp_path):
    """Ball probe at boot, cutter after the operator's change (plant and PC together), the
    cavity milled with roughing + finishing within a millimetre of the plan (true pose).  The
    PC has no calibration here, so its cutter offset is the nominal one: off by exactly the
    plant's mount error (judged against the plant's true tool)."""
    spec = RunSpec("full", seed=5, overrides=(
        SMALL, ("plant.errors.tool_offset_m", ",".join(map(str, MOUNT_ERROR)))))
    r = execute(spec, tmp_path, plot=True)
    assert r.outcome == "completed", r.error
    kinds = [e["kind"] for e in r.events]
    assert kinds.index("tool_mounted") < kinds.index("tool_changed") < kinds.index("mill_plan")
    m = r.metrics
    assert m["tool"] == "cutter" and m["registration"] == "true_pose"
    assert m["tool_offset_error_mm"] == pytest.approx(np.linalg.norm(MOUNT_ERROR) * 1e3,
                                                      abs=1e-9)
    assert m["peak_force_n"] <= m["max_force_n"]
    assert 0.0 <= m["overcut_mm"] < 1.5 and m["undercut_mm"] < 1.0 and m["cavity_rms_mm"] < 0.5
    for name in ("mill_path.png", "cavity_deviation.png"):
        assert (tmp_path / name).stat().st_size > 10_000
