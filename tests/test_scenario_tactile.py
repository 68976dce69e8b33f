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
@pytest.mark.parametrize("seed", [3, 17])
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
