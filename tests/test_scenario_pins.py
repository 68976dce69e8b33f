"""Pin registration end to end, judged by the plant's femur pose and pin seats (slow)."""

from __future__ import annotations

import pytest

from harness.run import RunSpec, execute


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
