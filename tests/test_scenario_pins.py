"""Pin registration end to end, judged by the plant's femur pose and pin seats (slow)."""

from __future__ import annotations

import numpy as np
import pytest
from femurpose import random_femur

from harness.run import RunSpec, execute
from plant.posed import rotation_zyx


@pytest.mark.slow
def test_registration_of_a_random_femur_pose_with_tilted_pins() -> None:
    """Pins within 0.2 mm, TRE at the cavity within 0.5 mm, transform = plant.femur.pose."""
    rng = np.random.default_rng(2024)
    over = random_femur(rng)
    res = execute(RunSpec("pin-registration", 6, over))
    m = res.metrics
    assert res.outcome == "completed" and not m["failures"], m
    assert len(m["pin_errors_mm"]) == 3 and max(m["pin_errors_mm"]) < 0.2, m["pin_errors_mm"]
    assert m["tre_mm"] < 0.5
    pose = dict(over)["plant.femur.pose"]
    mat = np.asarray(m["registration"]["ct_to_base"])
    assert np.allclose(mat[:3, 3], pose[:3], atol=3e-4)
    rel = mat[:3, :3].T @ np.asarray(rotation_zyx(*pose[3:]))
    assert np.degrees(np.arccos(np.clip((np.trace(rel) - 1) / 2, -1, 1))) < 0.5
    assert m["predicted_tre_mm"] > 0.0


@pytest.mark.slow
def test_refused_confirmation_ends_ball_in_cone_safely() -> None:
    """A refusal records no pin, retracts, and the run completes without pause or stop."""
    res = execute(RunSpec("pin-registration", 1, (("scenario.pins", 1),
                                                  ("scenario.confirm", "no"))))
    m = res.metrics
    assert res.outcome == "completed", res.outcome
    assert m["refused"] == 1 and m["pin_errors_mm"] == [] and not m["failures"]
    kinds = {e["kind"] for e in res.events}
    assert not kinds & {"pause", "force_stop", "fault"}


@pytest.mark.slow
def test_ball_left_beside_the_socket_is_a_suspect_seat_not_a_pin() -> None:
    """On the flat of the head the lateral check gives way: suspect, refused, no pin."""
    res = execute(RunSpec("pin-registration", 2, (("scenario.pins", 1),
                                                  ("scenario.socket_miss_m", 0.002))))
    m = res.metrics
    assert m["suspect_seats"] == 1 and m["pin_errors_mm"] == []
    assert res.outcome == "completed"
