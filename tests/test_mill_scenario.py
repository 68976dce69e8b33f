"""The `mill` scenario end to end: force-controlled velocity against the constant feed."""

from __future__ import annotations

import pytest

from harness.cli import main
from harness.run import RunSpec, execute

# Shallow and long: cortex, then core; lines along x make most of the path.  Vertical travel
# is the warp's slowest (1.2 mm/s in air, kz), slower than the constant feed's 4 mm/s: a small
# deep cavity (10 x 8 x 7 mm, as this test used before the stiffness per direction) is milled
# faster at the constant feed (docs/milling.md, "Milling time: a stiffness per direction").
SMALL = ("mill.cavity_size_m", "0.020,0.010,0.006")
# The single roughing path: its passes are 2 mm apart, so progress along the path is defined
# from the true tip (the finishing pass's contours and floor lines are 1 mm apart, within
# twice the tracking error: path_progress cannot tell them apart).
ROUGH_ONLY = ("mill.finish_allowance_m", "0")


@pytest.fixture(scope="module")
def both_feeds():
    runs = {}
    for fcv in (True, False):
        spec = RunSpec("mill", seed=3,
                       overrides=(SMALL, ROUGH_ONLY, ("mill.fcv", str(fcv).lower())))
        runs[fcv] = execute(spec)
    return runs


@pytest.mark.slow
def test_force_control_mills_the_same_path_faster_within_max_force(both_feeds):
    """Same path, same bone: at least 30 % faster with force-controlled velocity, the true
    force at or below MaxForce in both runs, the tool never going back along the path."""
    fcv, const = both_feeds[True], both_feeds[False]
    for r in (fcv, const):
        assert r.outcome == "completed", r.error
        m = r.metrics
        assert m["peak_force_n"] <= m["max_force_n"]
        assert m["min_path_velocity_mm_s"] > -0.5    # 20 ms differences of the true tip
        assert m["removal_spheres"] > 50
    assert const.metrics["mill_time_s"] >= 1.3 * fcv.metrics["mill_time_s"]
    vol_f, vol_c = fcv.metrics["removed_volume_mm3"], const.metrics["removed_volume_mm3"]
    assert vol_f == pytest.approx(vol_c, rel=0.05)   # the same cavity was cut


@pytest.mark.slow
def test_cavity_close_to_plan(both_feeds):
    """With the true registration the cut cavity stays within a millimetre of the plan."""
    for r in both_feeds.values():
        m = r.metrics
        assert 0.0 <= m["overcut_mm"] < 1.0
        assert 0.0 <= m["undercut_mm"] < 1.0
        assert m["cavity_rms_mm"] < 0.5


@pytest.mark.parametrize("arg,needle", [
    ("mill.fcv=maybe", "mill.fcv"),
    ("mill.cavity_size_m=0.2,0.01,0.01", "mill.cavity_size_m"),
    ("mill.feed_margin=1.5", "feed_margin"),
    ("mill.tool_stiffness_n_per_m=1.5e5", "mill.tool_stiffness_n_per_m"),  # x, y, z now
    ("mill.tool_stiffness_n_per_m=5e4,2.5e4,0", "tool_stiffness_n_per_m"),
])
def test_bad_mill_settings_are_one_line_exit_2(arg, needle, capsys, tmp_path):
    assert main(["run", "mill", "--set", arg, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0]
