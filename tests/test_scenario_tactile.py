"""End-to-end tactile scenarios judged by the plant's ground truth (slow)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from harness.run import RunSpec, execute


def _random_post(rng: np.random.Generator) -> tuple[tuple[str, str], ...]:
    """A post somewhere on the table within reach, clear of the femur block."""
    r = rng.uniform(0.38, 0.62)
    a = rng.choice([-1.0, 1.0]) * rng.uniform(0.45, 1.2)
    h = rng.uniform(0.08, 0.16)
    return (("plant.post.centre_xy_m", f"{r * math.cos(a)},{r * math.sin(a)}"),
            ("plant.post.height_m", str(h)))


@pytest.mark.slow
@pytest.mark.parametrize("seed", [3])
def test_point_of_contact_within_50_um_top_and_side_post_anywhere(seed: int) -> None:
    """Both directions within 0.05 mm of the true surface; side >= 3x softer than top."""
    rng = np.random.default_rng(1000 + seed)
    over = _random_post(rng) + (("scenario.side_azimuth_deg", str(rng.uniform(-180, 180))),)
    res = execute(RunSpec("point-of-contact", seed, over))
    m = res.metrics
    assert res.outcome == "completed", (res.outcome, m.get("failures"))
    assert len(m["contact_points_m"]) == 2 and not m["failures"]
    assert all(abs(e) < 0.05 for e in m["contact_errors_mm"]), m["contact_errors_mm"]
    top_k, side_k = m["stiffness_n_per_m"]
    assert top_k >= 3.0 * side_k


@pytest.mark.slow
def test_guiding_nonlinear_gain_light_pull_much_slower_and_no_drift_in_deadband() -> None:
    """Section 4.2 on the true tip: 1 N >= 10x slower than 30 N; 10 s inside the deadband."""
    res = execute(RunSpec("guide", 2))
    m = res.metrics
    assert res.outcome == "completed" and not m["failures"]
    assert m["speed_heavy_mm_s"] > 10.0  # a heavy pull really moves the tool
    assert m["speed_heavy_mm_s"] >= 10.0 * m["speed_light_mm_s"]
    assert m["deadband_hold_s"] >= 10.0
    assert m["deadband_drift_mm"] < 0.02  # elastic give only, no creeping


@pytest.mark.slow
def test_calibration_recovers_a_random_tool_offset_error() -> None:
    """Fitted ball-probe offset within 0.1 mm of offset_m + plant.errors.tool_offset_m."""
    rng = np.random.default_rng(77)
    err = rng.uniform(-0.0015, 0.0015, 3)
    over = (("plant.errors.tool_offset_m", ",".join(str(v) for v in err)),
            ("scenario.orientations", "0,0,2.2,0.4,-2.2,0.4"))
    res = execute(RunSpec("calibration", 4, over))
    m = res.metrics
    assert res.outcome == "completed" and not m["failures"], m
    from plant.config import PlantConfig

    truth = np.asarray(PlantConfig().tool("ball_probe").offset_m) + err
    assert np.linalg.norm(np.asarray(m["tool_offset_m"]) - truth) * 1e3 < 0.1


@pytest.mark.slow
def test_fcomply_against_the_post_is_stable_at_default_gain_and_cycles_past_the_limit() -> None:
    """Default gain: force spread at the noise level; 6e-3 (m/s)/N, past the discrete-time
    limit 2 / (T k) with k ~ 2.2e4 N/m: a limit cycle."""
    quiet = execute(RunSpec("fcomply-contact", 1)).metrics
    assert abs(quiet["force_mean_n"] - 5.0) < 0.5 and quiet["force_std_n"] < 0.3, quiet
    loud = execute(RunSpec("fcomply-contact", 1, (("scenario.gain", "6e-3"),))).metrics
    assert loud["force_std_n"] > 1.0, loud
