"""Joint mechanics, amplifiers, power rail, brakes and encoders."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from plant import Plant, PlantConfig
from plant.config import PITCH, ROLL, THETA1, Z

G = 9.81


def _plant(**kw: object) -> Plant:
    return Plant(PlantConfig(with_environment=False, **kw), np.random.default_rng(1))


def _run(p: Plant, t_s: float, calls_per_ms: int = 4) -> None:
    n = round(t_s * 1000 * calls_per_ms)
    t0 = p.t_ns
    for k in range(1, n + 1):
        p.advance_to(t0 + k * 1_000_000 // calls_per_ms)


def test_convenience_properties_closed_form() -> None:
    cfg = PlantConfig()
    t1 = cfg.joints[THETA1]
    assert math.isclose(t1.motor_counts_per_unit, 8000 * 100 / (2 * math.pi))
    assert math.isclose(t1.output_counts_per_unit, 80000 / (2 * math.pi))
    assert math.isclose(t1.output_torque_per_volt, 1.0 * 0.5 * 100)
    z = cfg.joints[Z]
    # Z: 2:1 belt into a 10 mm lead screw -> 1 motor rev = 5 mm of quill
    assert math.isclose(z.motor_counts_per_unit, 8000 / 0.005)
    assert math.isclose(z.output_counts_per_unit, 10000 / 0.010)
    assert math.isclose(z.output_torque_per_volt, 0.5 * 0.15 * 2 * math.pi / 0.005)
    assert math.isclose(cfg.gravity_load, 6.0 * G)
    assert math.isclose(z.nominal_inertia, 6.0 + 1e-5 * (2 * math.pi / 0.005) ** 2)


def test_encoders_are_quantised_floor_counts() -> None:
    cfg = PlantConfig(with_environment=False)
    cpu = cfg.joints[ROLL].motor_counts_per_unit
    ocpu = cfg.joints[ROLL].output_counts_per_unit
    for roll in (0.0, 0.1, -0.1, 1.0 / cpu * 0.5, -1.0 / cpu * 0.5, 3.0 / cpu):
        p = Plant(replace(cfg, initial_q=(0.0, 1.5, 0.45, roll, 0.0)), np.random.default_rng(0))
        assert isinstance(p.motor_encoder_counts(ROLL), int)
        assert p.motor_encoder_counts(ROLL) == math.floor(roll * 4000 * 50 / (2 * math.pi))
        assert p.output_encoder_counts(ROLL) == math.floor(roll * 40000 / (2 * math.pi))
    del ocpu


def test_power_off_gives_no_motor_torque() -> None:
    p = _plant()
    for a in range(5):
        p.set_amp_enable(a, True)
        p.set_amp_input(a, 5.0)
    q0 = p.truth().q
    _run(p, 0.2)
    tr = p.truth()
    assert tr.motor_torque == (0.0,) * 5
    assert np.allclose(tr.q[:2] + tr.q[3:], q0[:2] + q0[3:], atol=1e-9)   # nothing moves
    assert all(tr.brakes[i] == (i == Z) for i in range(5))


def test_power_on_torque_accelerates_like_closed_form() -> None:
    """Roll axis from rest with 1 V: d(omega)/dt = (tau - coulomb) / (J_out + J_motor/r^2)."""
    p = _plant()
    p.set_power(True)
    p.set_amp_enable(ROLL, True)
    p.set_amp_input(ROLL, 1.0)
    j = p.cfg.joints[ROLL]
    tau = 1.0 * 1.0 * 0.1 * 50
    _run(p, 0.05)
    tr = p.truth()
    # Over 50 ms the compliance has rung out (damped); average velocity of motor and link
    # against the rigid-body prediction with viscous friction: w(t) = w_inf (1 - exp(-t/T)).
    jt = 0.02 + 2e-5 * 50 ** 2
    w_inf = (tau - j.coulomb_friction) / j.viscous_friction
    t_c = jt / j.viscous_friction
    expect = w_inf * (1 - math.exp(-0.05 / t_c))
    assert math.isclose(tr.motor_qd[ROLL], expect, rel_tol=0.03)
    assert tr.motor_torque[ROLL] == tau


def test_current_limit() -> None:
    p = _plant()
    p.set_power(True)
    p.set_amp_enable(PITCH, True)
    p.set_amp_input(PITCH, 9.0)      # 9 A requested, 4 A limit
    assert math.isclose(p.truth().motor_torque[PITCH], 4.0 * 0.1 * 50)


def test_z_brake_holds_and_compliance_separates_the_encoders() -> None:
    """Power off: the brake clamps the Z motor, the quill sags by m g / k on the joint spring,
    so the redundant (output) encoder and the primary (motor) encoder disagree by that much."""
    p = _plant()
    _run(p, 0.3)
    tr = p.truth()
    cfg = p.cfg
    zj = cfg.joints[Z]
    assert abs(tr.qd[Z]) < 1e-6 and tr.motor_qd[Z] == 0.0
    sag = 6.0 * G / 1.0e6
    assert math.isclose(tr.motor_q[Z] - tr.q[Z], sag, rel_tol=1e-3)
    motor_pos = p.motor_encoder_counts(Z) / zj.motor_counts_per_unit
    out_pos = p.output_encoder_counts(Z) / zj.output_counts_per_unit
    res = 1.0 / zj.motor_counts_per_unit + 1.0 / zj.output_counts_per_unit
    assert abs((motor_pos - out_pos) - sag) <= res
    assert abs(motor_pos - out_pos) > 20 * 1.0 / zj.output_counts_per_unit


def test_z_falls_when_powered_with_zero_current() -> None:
    p = _plant()
    p.set_power(True)
    p.set_amp_enable(Z, True)
    _run(p, 0.05)
    assert p.truth().qd[Z] < -0.05     # brake released, nothing holds the quill


def test_disabled_amplifier_brakes_and_gives_no_torque() -> None:
    p = _plant()
    p.set_power(True)
    p.set_amp_input(THETA1, 2.0)
    assert p.truth().motor_torque[THETA1] == 0.0
    p.set_amp_enable(THETA1, True)
    assert p.truth().motor_torque[THETA1] == 2.0 * 50.0


def test_advance_rejects_the_past_and_accepts_equal_time() -> None:
    p = _plant()
    p.advance_to(1_000_000)
    p.advance_to(1_000_000)
    try:
        p.advance_to(999_999)
    except ValueError:
        pass
    else:
        raise AssertionError("advance_to into the past must raise")


def test_z_feed_forward_follows_the_configured_gravity() -> None:
    """With gravity set to Mars's, the ACC firmware's Z feed-forward is the moving mass times
    that gravity, and it holds the plant's quill still (the weight has one source)."""
    from emulator.config import SystemConfig
    from harness.config import apply_overrides

    g_mars = 3.71
    cfg = apply_overrides(SystemConfig(), {"plant.gravity_mps2": str(g_mars)})
    chans = [c for i in range(3) for c in cfg.acc_firmware(i).channels]
    z_chan = next(c for c in chans if c.name == "z")
    weight_n = 6.0 * g_mars                       # the Z mass of the drawing, at that gravity
    assert math.isclose(z_chan.gravity_load, weight_n)
    assert all(c.gravity_load == 0.0 for c in chans if c.name != "z")
    # The feed-forward alone, through the Z amplifier, holds the quill against the weight.
    p = Plant(replace(cfg.plant, with_environment=False), np.random.default_rng(0))
    p.set_power(True)
    p.set_amp_enable(Z, True)
    p.set_amp_input(Z, z_chan.gravity_load / z_chan.torque_per_volt)
    z0 = p.truth().q[Z]
    _run(p, 0.5)
    assert abs(p.truth().q[Z] - z0) < 1e-6
