"""Contact: step independence, passivity, ball-in-cone, force sensor, stiffness anisotropy."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from plant import Plant, PlantConfig
from plant import kinematics as K
from plant.config import Z
from plant.contact import Material, Plane
from plant.sensors import tool_compliance_flange

G = 9.81
PHASES_NS = (210_000, 470_000, 830_000, 1_000_000)   # four boards sampling at 1 kHz


def _run(p: Plant, t_s: float) -> None:
    base = p.t_ns
    for ms in range(1, round(t_s * 1000) + 1):
        for o in PHASES_NS:
            p.advance_to(base + (ms - 1) * 1_000_000 + o)


def _place(p: Plant, tip: tuple[float, float, float], yaw: float = 0.3,
           pitch: float = 0.0) -> None:
    q = K.inverse((*tip, yaw, pitch), p.cfg.geometry.l1_m, p.cfg.geometry.l2_m,
                  p.cfg.tool(p.tool).offset_m, 1)
    p.reset_state(q)


def _powered(p: Plant, z_push_n: float) -> None:
    """Power on, all amplifiers enabled at 0 V except Z, which leaves z_push_n of the weight."""
    p.set_power(True)
    for a in range(5):
        p.set_amp_enable(a, True)
    zj = p.cfg.joints[Z]
    p.set_amp_input(Z, (p.cfg.gravity_load - z_push_n) / zj.output_torque_per_volt)


def _no_coulomb_z(cfg: PlantConfig) -> PlantConfig:
    js = list(cfg.joints)
    js[Z] = replace(js[Z], coulomb_friction=0.0)
    return replace(cfg, joints=tuple(js))


def _static_force(max_step_s: float) -> float:
    cfg = _no_coulomb_z(PlantConfig(with_environment=False, max_step_s=max_step_s))
    p = Plant(cfg, np.random.default_rng(0))
    p.add_primitive(Plane("floor", (0.0, 0.0, 0.1), (0.0, 0.0, 1.0)))
    _place(p, (0.5, 0.2, 0.1 + 0.0015 + 0.001))
    _powered(p, 30.0)
    _run(p, 1.0)
    return p.truth().contact_force_n[2]


def test_halving_the_step_changes_the_static_force_by_under_1_percent() -> None:
    f1 = _static_force(5e-4)
    f2 = _static_force(2.5e-4)
    assert abs(f1 - f2) / f2 < 0.01
    # and both equal the closed-form load: 30 N left of the weight (no Coulomb on Z)
    assert math.isclose(f1, 30.0, rel_tol=0.005)


def _energy(p: Plant, k_contact: float) -> float:
    """Mechanical energy from the truth state and the configuration, computed independently
    of the plant's integrator: kinetic + joint springs + gravity - work of constant motor
    torques + contact and end-effector springs."""
    cfg = p.cfg
    tr = p.truth()
    q, v, xm, vm = tr.q, tr.qd, tr.motor_q, tr.motor_qd
    lk = cfg.links
    m11, m12, m22 = K.scara_inertia(q[1], lk.m1_kg, lk.lc1_m, lk.i1_kgm2, lk.m2_kg, lk.lc2_m,
                                    lk.i2_kgm2, cfg.geometry.l1_m)
    js = cfg.joints
    e = 0.5 * (m11 * v[0] ** 2 + 2 * m12 * v[0] * v[1] + m22 * v[1] ** 2)
    e += sum(0.5 * js[i].output_inertia * v[i] ** 2 for i in (2, 3, 4))
    e += sum(0.5 * j.reflected_motor_inertia * w ** 2 for j, w in zip(js, vm, strict=True))
    e += sum(0.5 * j.stiffness * (a - b) ** 2 for j, a, b in zip(js, xm, q, strict=True))
    e += cfg.gravity_load * q[2] - lk.pitch_gravity_moment_kgm * G * math.cos(q[4])
    e -= sum(t * x for t, x in zip(tr.motor_torque, xm, strict=True))
    e += sum(0.5 * k_contact * c.penetration_m ** 2 for c in tr.contacts)
    d = np.array(tr.tip_m) - np.array(tr.tip_rigid_m)
    tool = cfg.tool(tr.tool)
    cf = np.array(tool_compliance_flange(tool, cfg.sensor, cfg.geometry.sensor_offset_m,
                                         tool.offset_m))
    r = np.array(tr.rotation)
    e += 0.5 * d @ np.linalg.solve(r @ cf @ r.T, d)
    return e


@pytest.mark.parametrize("tilt_rad, push_n", [(0.0, 0.0), (0.6, 25.0)])
def test_passive_contact_never_gains_energy(tilt_rad: float, push_n: float) -> None:
    """Drop onto a floor (Z motor free, gravity only), and push with a constant Z force onto
    a frictionless slope: energy (incl. the constant inputs' potential) must not grow."""
    cfg = PlantConfig(with_environment=False)
    p = Plant(cfg, np.random.default_rng(0))
    k = 1.0e6
    n = (math.sin(tilt_rad), 0.0, math.cos(tilt_rad))
    p.add_primitive(Plane("slope", (0.5, 0.2, 0.1), n, Material(k, 0.0, 0.0, 5.0)))
    _place(p, (0.5 + 0.0045 * n[0], 0.2, 0.1 + 0.0045 * n[2]))   # 3 mm clear
    _powered(p, cfg.gravity_load if push_n == 0.0 else push_n)
    e0 = _energy(p, k)
    scale = cfg.gravity_load * 0.003       # energy released by the 3 mm fall
    prev = e0
    worst_rise = 0.0
    touched = False
    for step in range(1, 3001):           # 0.75 s at 4 calls per ms
        p.advance_to(step * 250_000)
        e = _energy(p, k)
        worst_rise = max(worst_rise, e - prev)
        assert e <= e0 + 0.01 * scale
        touched = touched or bool(p.truth().contacts)
        prev = e
    assert touched
    assert worst_rise < 0.01 * scale
    assert prev < e0 - 0.3 * scale         # the impact dissipated a good part of it


@pytest.mark.parametrize("offset_mm, angle_deg", [(1.0, 0.0), (1.0, 110.0), (0.7, 230.0),
                                                  (0.4, 300.0)])
def test_ball_in_cone_settles_on_the_socket_axis(offset_mm: float, angle_deg: float) -> None:
    """3 mm ball pressed along the socket axis (Z weight minus amplifier: 20 N) from a lateral
    offset; arm joints free (0 V).  It seats on the axis at the closed-form height."""
    cfg = PlantConfig()
    p = Plant(cfg, np.random.default_rng(5))
    pin = p.workspace.pins[0]
    a = math.radians(angle_deg)
    _place(p, (pin.cx + offset_mm * 1e-3 * math.cos(a), pin.cy + offset_mm * 1e-3 * math.sin(a),
               pin.z0 + 0.0025))
    _powered(p, 20.0)
    _run(p, 1.2)
    tr = p.truth()
    rho = math.hypot(tr.tip_m[0] - pin.cx, tr.tip_m[1] - pin.cy)
    assert rho < 0.05e-3
    # seat height: ball radius / sin(45 deg) above the cone apex, apex 1.25 mm deep
    seat = 1.5e-3 * math.sqrt(2.0) - 1.25e-3
    assert abs(tr.tip_m[2] - (pin.z0 + seat)) < 0.02e-3
    assert math.isclose(tr.pin_seats_m[0][2], pin.z0 + seat, abs_tol=1e-12)
    # the reaction is the push, within the Z axis' Coulomb band
    fz = tr.contact_force_n[2]
    assert 20.0 - 10.0 - 0.5 <= fz <= 20.0 + 10.0 + 0.5
    # Force sensor, converted back with the nominal gains and offsets, reads the reaction
    # plus the tool's weight, in the sensor frame (R^T of the base-frame load), within noise.
    s = cfg.sensor
    r = np.array(tr.rotation)
    load_b = np.array(tr.contact_force_n) + np.array([0.0, 0.0, -cfg.tool("ball_probe").mass_kg
                                                      * G])
    expect_f = r.T @ load_b
    sig_n = np.array(s.noise_std_v[:3]) / np.array(s.volts_per_unit[:3])
    n = 200
    samples = np.array([p.force_sensor_volts() for _ in range(n)])
    f_meas = (samples[:, :3] - np.array(s.offset_v[:3])) / np.array(s.volts_per_unit[:3])
    assert np.all(np.abs(f_meas[0] - expect_f) < 5 * sig_n)
    assert np.all(np.abs(f_meas.mean(axis=0) - expect_f) < 5 * sig_n / math.sqrt(n))
    assert np.all(f_meas.std(axis=0) < 1.3 * sig_n)


def test_effective_stiffness_depends_on_direction_and_orientation() -> None:
    """Series stiffness seen at the tool: 1 / (1/k_contact + n^T C n), C from beam and sensor
    formulas computed here by hand."""
    cfg = PlantConfig()
    tool = cfg.tool("ball_probe")
    kx, _, kz, krx, _, _ = cfg.sensor.stiffness
    lever = 0.25 - 0.05
    i_m4 = math.pi * 0.010 ** 4 / 64
    bend = 0.15 ** 3 / (3 * 2e11 * i_m4)
    axial = 0.15 / (2e11 * math.pi * 0.010 ** 2 / 4)
    c_lat = 1 / kx + lever ** 2 / krx + bend
    c_ax = 1 / kz + axial
    cf = np.array(tool_compliance_flange(tool, cfg.sensor, 0.05, tool.offset_m))
    assert np.allclose(np.diag(cf), (c_lat, c_lat, c_ax))
    assert c_lat > 20 * c_ax                    # soft sideways, stiff along the axis
    # A tilted tool pressing on a frictionless floor (pitch held by its brake): the floor
    # sees a mix of the two compliances.
    k_eff_seen = []
    for pitch in (0.0, 0.5):
        cfg = _no_coulomb_z(PlantConfig(with_environment=False))
        js = list(cfg.joints)
        js[4] = replace(js[4], brake_holding=50.0)
        p = Plant(replace(cfg, joints=tuple(js)), np.random.default_rng(0))
        k_c = 1.0e6
        p.add_primitive(Plane("floor", (0.0, 0.0, 0.1), (0.0, 0.0, 1.0),
                              Material(k_c, 0.0, 0.0, 5.0)))
        _place(p, (0.5, 0.2, 0.1 + 0.0015 + 0.0005), pitch=pitch)
        _powered(p, 30.0)
        p.set_amp_enable(4, False)
        _run(p, 1.5)       # the braked pitch against the floor is a lightly damped mode
        tr = p.truth()
        assert math.isclose(tr.contact_force_n[2], 30.0, rel_tol=0.01)
        n_f = np.array(tr.rotation).T @ np.array([0.0, 0.0, 1.0])   # floor normal, flange
        k_eff = 1.0 / (1.0 / k_c + n_f @ cf @ n_f)
        # rigid-tool interpenetration = normal force / effective stiffness
        pen_rigid = 0.1 + 0.0015 - tr.tip_rigid_m[2]
        assert math.isclose(tr.contact_force_n[2] / pen_rigid, k_eff, rel_tol=0.02)
        k_eff_seen.append(k_eff)
    assert k_eff_seen[0] > 3 * k_eff_seen[1]
