"""Force path of the PC: tool identification, compensation, Figure 2 and section 4.2 gains."""

from __future__ import annotations

import math

import numpy as np
import pytest

from firmware import kinematics as kin
from firmware.commands import FComply
from firmware.forcecontrol import Compensator, constraint_rotation, deadband_gain, nonlinear_gain
from firmware.forcemodel import ForceModel, IdentificationError, identify, tare
from plant.config import PlantConfig
from plant.plant import Plant

LBF_N = 4.4482216152605


def _plant_wrench_at_rest(q: tuple[float, ...]) -> tuple[float, ...]:
    """The plant's noise-free sensor wrench with the arm at rest at q in free space."""
    plant = Plant(PlantConfig(with_environment=False), np.random.default_rng(0))
    plant.reset_state(q)
    return plant.sensor_wrench()


def test_identified_tool_model_zeroes_the_plants_wrench_at_any_pitch_and_yaw() -> None:
    """Identified from five pitches, the compensation leaves < 1 mN at other poses."""
    p = kin.KinematicParams()
    pitches = (-0.6, -0.3, 0.0, 0.3, 0.6)
    qs = [(0.2, 1.4, 0.45, 0.3, pt) for pt in pitches]
    model = identify([kin.fk_rotation(q, p) for q in qs], [_plant_wrench_at_rest(q) for q in qs])
    tool = PlantConfig().tool("ball_probe")
    assert model.mass_kg == pytest.approx(tool.mass_kg, rel=1e-6)
    # centre of mass in the sensor frame: flange z from the sensor origin
    assert model.com_m[2] == pytest.approx(tool.com_m[2] - PlantConfig().geometry.sensor_offset_m,
                                           abs=1e-6)
    rng = np.random.default_rng(5)
    for _ in range(10):
        q = (rng.uniform(-1, 1), rng.uniform(0.5, 2.0), 0.4, rng.uniform(-3, 3),
             rng.uniform(-1.2, 1.2))
        w = model.compensate(_plant_wrench_at_rest(q), kin.fk_rotation(q, p))
        assert max(abs(v) for v in w) < 1e-6


def test_identify_recovers_bias_mass_and_com_from_noisy_samples() -> None:
    """Synthetic wrenches from an independent formula: F = b + m g_s, M = b_m + c x m g_s."""
    rng = np.random.default_rng(11)
    bias = rng.normal(0.0, 0.3, 6)
    m, c = 0.8, np.array([0.004, -0.002, 0.07])
    rots, ws = [], []
    for pitch in np.linspace(-1.0, 1.0, 7):
        r = kin.rotation(rng.uniform(-3, 3), pitch)
        gs = r.T @ np.array([0.0, 0.0, -9.81])
        w = np.concatenate([bias[:3] + m * gs, bias[3:] + np.cross(c, m * gs)])
        rots.append(r)
        ws.append(w + rng.normal(0.0, [0.01] * 3 + [0.001] * 3))  # averaged sensor noise
    model = identify(rots, ws)
    assert model.mass_kg == pytest.approx(m, abs=0.002)
    assert np.allclose(model.com_m, c, atol=1e-3)
    assert np.allclose(model.bias, bias, atol=0.01)


def test_identify_refuses_too_few_pitches() -> None:
    """Yaw does not tilt the tool against gravity: two pitches cannot give the moments."""
    rots = [kin.rotation(y, p) for y in (0.0, 1.0, 2.0) for p in (0.0, 0.5)]
    with pytest.raises(IdentificationError):
        identify(rots, [np.zeros(6)] * len(rots))


def test_tare_keeps_the_tool_and_rezeroes_the_bias() -> None:
    m0 = ForceModel((0.0,) * 6, 0.35, (0.0, 0.0, 0.08))
    r = kin.rotation(0.4, 0.3)
    raw = np.asarray(m0.gravity_wrench(r)) + np.array([0.2, -0.1, 0.3, 0.01, 0.0, -0.02])
    m1 = tare(m0, r, raw)
    assert max(abs(v) for v in m1.compensate(raw, r)) < 1e-12
    assert m1.mass_kg == m0.mass_kg


def test_figure2_deadband_and_saturation() -> None:
    """Zero inside the band, slope K outside it (continuous), norm-saturated."""
    assert deadband_gain(0.2, 1e-3, 0.25) == 0.0
    assert deadband_gain(-0.2, 1e-3, 0.25) == 0.0
    assert deadband_gain(1.25, 1e-3, 0.25) == pytest.approx(1e-3)
    assert deadband_gain(-1.25, 1e-3, 0.25) == pytest.approx(-1e-3)
    comp = Compensator(FComply(gains=(1e-2,) * 3 + (0.0,) * 3, deadband=(0.0,) * 6,
                               v_max_m_s=0.02))
    v, w = comp.velocity(np.array([30.0, 40.0, 0.0, 0, 0, 0]), 50.0)
    assert np.linalg.norm(v) == pytest.approx(0.02) and v[1] / v[0] == pytest.approx(4 / 3)
    assert not w.any()


def test_nonlinear_gain_follows_section_4_2() -> None:
    """K exp(1 - MaxForce/ForceMag), clamped: K at MaxForce and above, tiny at a light pull."""
    k, fmax, fmin = 2e-3, 8 * LBF_N, 0.05
    assert nonlinear_gain(k, 100.0, fmax, fmin) == pytest.approx(k)
    assert nonlinear_gain(k, 10.0, fmax, fmin) == pytest.approx(k * math.exp(1 - fmax / 10.0))
    assert nonlinear_gain(k, 0.0, fmax, fmin) == pytest.approx(k * math.exp(1 - fmax / fmin))
    v1 = nonlinear_gain(k, 1.0, fmax, fmin) * 1.0
    v30 = nonlinear_gain(k, 30.0, fmax, fmin) * 30.0
    assert v30 > 10 * v1


def test_constraint_frames() -> None:
    p = kin.KinematicParams()
    q = (0.2, 1.0, 0.4, 0.3, 0.2)
    assert np.allclose(constraint_rotation("world", q, p), np.eye(3))
    assert np.allclose(constraint_rotation("tool", q, p), kin.fk_rotation(q, p))
    r = kin.rotation(0.7, -0.4)
    assert np.allclose(constraint_rotation(tuple(r.ravel()), q, p), r)
    with pytest.raises(ValueError):
        constraint_rotation((1, 0, 0, 0, 1, 0, 0, 0, -1), q, p)  # a reflection
    with pytest.raises(ValueError):
        constraint_rotation("elbow", q, p)
