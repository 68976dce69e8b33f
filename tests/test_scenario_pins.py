"""Pin registration end to end, judged by the plant's femur pose and pin seats (slow)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from harness.plan import default_cavity_ct
from harness.run import RunSpec, execute
from plant.config import PlantConfig

# The reachable workspace the femur block is drawn from (x, y, z in m; rx, ry, rz in rad):
# the block on the table in front of the robot, turned about the vertical and tipped, with
# every pin reachable with the tool vertical.  Pins lean up to 20 degrees in the CT frame.
POSE_LO = (0.52, -0.08, 0.08, -0.15, -0.15, -0.6)
POSE_HI = (0.60, 0.08, 0.12, 0.15, 0.15, 0.6)
MAX_TILT_DEG = 20.0


def random_femur(rng: np.random.Generator) -> tuple[tuple[str, object], ...]:
    """Overrides placing the femur block at random in the ranges and tilting each pin by a
    random angle up to MAX_TILT_DEG about a random azimuth."""
    pose = [float(v) for v in rng.uniform(POSE_LO, POSE_HI)]
    axes = []
    for _ in range(3):
        tilt, az = math.radians(rng.uniform(0.0, MAX_TILT_DEG)), rng.uniform(0.0, 2 * math.pi)
        axes.append([math.sin(tilt) * math.cos(az), math.sin(tilt) * math.sin(az),
                     math.cos(tilt)])
    return (("plant.femur.pose", pose), ("plant.femur.pin_axes_ct", axes))


@pytest.mark.slow
@pytest.mark.parametrize("seed", [31, 32])
def test_registration_of_a_random_femur_pose_with_tilted_pins(seed: int) -> None:
    """Each pin within 0.2 mm of its true seat, the registered transform against
    plant.femur.pose itself: TRE at the cavity within 0.5 mm, small rotation error.  The
    truth here is computed from the pose and the pin drawing (scipy's rotation, the cone's
    seat height), not from the plant's or the harness's own answers."""
    over = random_femur(np.random.default_rng(seed))
    res = execute(RunSpec("pin-registration", seed, over))
    m = res.metrics
    assert res.outcome == "completed" and not m["failures"], (over, m)
    pose = np.asarray(dict(over)["plant.femur.pose"])
    rot = Rotation.from_euler("ZYX", pose[5:2:-1]).as_matrix()  # R = Rz Ry Rx
    f = PlantConfig().femur
    rb = PlantConfig().tool("ball_probe").radius_m
    seat_h = rb / math.sin(f.socket_half_angle_rad) - f.socket_radius_m / math.tan(
        f.socket_half_angle_rad)
    found = [e for e in res.events if e["kind"] == "pin_found"]
    assert len(found) == 3 and not any(e["suspect"] for e in found), (over, m)
    for e, c, a in zip(found, f.pins_ct_m, dict(over)["plant.femur.pin_axes_ct"],
                       strict=True):
        seat = rot @ (np.asarray(c) + seat_h * np.asarray(a)) + pose[:3]
        err_mm = np.linalg.norm(np.asarray(e["centre_m"]) - seat) * 1e3
        assert err_mm < 0.2, (over, err_mm)
    mat = np.asarray(m["registration"]["ct_to_base"])
    cav = np.asarray(default_cavity_ct())
    tre_mm = np.linalg.norm(cav @ mat[:3, :3].T + mat[:3, 3] - (cav @ rot.T + pose[:3]),
                            axis=1).max() * 1e3
    assert tre_mm < 0.5, (over, tre_mm)
    rel = mat[:3, :3].T @ rot
    assert math.degrees(math.acos(np.clip((np.trace(rel) - 1) / 2, -1, 1))) < 0.5
    assert 0.0 < m["predicted_tre_mm"] < 0.5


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
