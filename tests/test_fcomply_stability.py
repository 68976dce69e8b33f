"""fcomply against the calibration post: stability judged on the true contact force (slow),
and the horizontal onset against the sampled-data loop model of tests/loop_model.py."""

from __future__ import annotations

import math

import pytest
from loop_model import onset_a

from emulator.config import SystemConfig
from harness.run import RunSpec, execute

TOP = (("scenario.surface", "top"),)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [2])
def test_vertical_fcomply_on_the_steel_top_holds_within_the_noise(seed: int) -> None:
    """Default gain, post top (5.5e5 N/m): the force stays within the sensor noise of the
    5 N asked (no stick-slip cycle: it never leaves contact)."""
    m = execute(RunSpec("fcomply-contact", seed, TOP)).metrics
    assert abs(m["force_mean_n"] - 5.0) < 0.3 and m["force_std_n"] < 0.25, m
    assert m["force_min_n"] > 4.0, m


@pytest.mark.slow
def test_without_friction_feedforward_the_z_axis_sticks_and_slips() -> None:
    """The cause: the same run with the ACC's Coulomb feed-forward off hunts between losing
    contact and twice the force asked."""
    m = execute(RunSpec("fcomply-contact", 2, TOP + (("servo.z.friction_ff", "0"),))).metrics
    assert m["force_std_n"] > 1.5 and m["force_min_n"] < 1.0, m


def _side_prediction() -> float:
    """The gain (m/s)/N at which tests/loop_model.py predicts the horizontal push on the
    post's side to start oscillating, from the default configuration."""
    cfg = SystemConfig()
    t_s = cfg.pc.clock.period_ns * 1e-9
    k_e = 2.1e4  # N/m: the side's stiffness as point-of-contact measures it (quasi-static)
    w = 2.0 * math.pi * cfg.servo.theta2.bandwidth_hz  # the arm's servo design
    w_w = 2.0 * math.pi * cfg.servo.pitch.bandwidth_hz  # the wrist's
    lever = cfg.plant.tool("ball_probe").offset_m[2]       # pitch axis to the ball centre
    m_wrist = cfg.plant.joints[4].nominal_inertia / lever ** 2
    x, y = cfg.plant.post.centre_xy_m
    c = math.cos(math.atan2(y, x))  # push radial, tool yaw 0: the pitch moves the tip along x
    theta = cfg.plant.joints[1]     # the lighter arm joint carries the push at the elbow
    m_arm = theta.nominal_inertia / cfg.plant.geometry.l2_m ** 2
    a = onset_a(load_ratio=k_e / (m_arm * w * w), wrist_ratio=k_e * c * c / (m_wrist * w * w),
                wrist_bandwidth_hz=w_w / (2.0 * math.pi), bandwidth_hz=w / (2.0 * math.pi),
                hi=4.0)
    return a / (k_e * t_s)


# Measured with the pitch servo at 20 Hz: the model gives 8.3e-3 (its wrist servo is no longer
# soft), the emulation's onset stayed between 3.0e-3 (std 0.51 N) and 3.5e-3 (2.26 N), as with
# the 8 Hz pitch (0.46 / 1.56 N). The wrist servo did not set it: the model lacks what does
# (open, docs/force-control.md). Strict: a model that agrees again makes this test fail until
# the marker goes.
@pytest.mark.xfail(strict=True, reason="loop model predicts 8.3e-3 (pitch servo at 20 Hz), "
                   "emulation onset 3.0e-3..3.5e-3: the model misses the mechanism")
@pytest.mark.slow
def test_horizontal_onset_matches_the_sampled_data_model() -> None:
    """Below the predicted onset (x 0.75) the side push is steady, above it (x 1.3) it
    oscillates: the emulation's onset lies within -25 % / +30 % of the model's."""
    g = _side_prediction()
    assert 2e-3 < g < 6e-3, g  # the model itself: near a = 1.3, not the rigid 2 / (T k)
    quiet = execute(RunSpec("fcomply-contact", 4, (("scenario.gain", f"{0.75 * g:.6g}"),)))
    loud = execute(RunSpec("fcomply-contact", 4, (("scenario.gain", f"{1.3 * g:.6g}"),)))
    assert quiet.metrics["force_std_n"] < 0.5, (g, quiet.metrics)
    assert loud.metrics["force_std_n"] > 1.0, (g, loud.metrics)


@pytest.mark.parametrize("delay_ticks", [0, 1])
def test_loop_model_reduces_to_the_closed_form_with_a_fast_servo(delay_ticks: int) -> None:
    """A fast servo (40 Hz), no path delays: the model's onset is the ideal loop's
    a_crit(d) = 2 sin(pi / (2 (2d + 1))) (d whole ticks of force age), within 5 %."""
    t_s = 0.0182
    a = onset_a(hi=3.0, bandwidth_hz=40.0, setpoint_delay_s=1e-4,
                force_age_s=delay_ticks * t_s)
    assert a == pytest.approx(2.0 * math.sin(math.pi / (2 * (2 * delay_ticks + 1))), rel=0.05)
