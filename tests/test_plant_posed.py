"""Posed primitives (moved femur, tilted pins) against the unmoved ones."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from plant.config import PlantConfig
from plant.contact import Pin
from plant.posed import Posed, axis_rotation, rotation_zyx
from plant.workspace import build_default


def test_rotation_zyx_is_rz_ry_rx() -> None:
    r = np.asarray(rotation_zyx(0.1, -0.2, 0.7))
    ref = Rotation.from_euler("ZYX", [0.7, -0.2, 0.1]).as_matrix()  # intrinsic Z-Y-X
    assert np.allclose(r, ref, atol=1e-12)


def test_axis_rotation_takes_z_to_the_axis() -> None:
    rng = np.random.default_rng(0)
    for _ in range(20):
        a = rng.normal(size=3)
        a /= np.linalg.norm(a)
        r = np.asarray(axis_rotation(a))
        assert np.allclose(r @ [0, 0, 1], a, atol=1e-12)
        assert np.allclose(r @ r.T, np.eye(3), atol=1e-12)


def test_posed_pin_answers_as_the_pin_in_its_own_frame() -> None:
    """Query of the moved pin at R p + o = the pin's query at p, normals rotated."""
    rng = np.random.default_rng(1)
    pin = Pin("p", (0.0, 0.0), 0.0, 0.0025, 0.02, 0.00125, math.radians(45.0))
    r = rotation_zyx(0.2, -0.3, 1.1)
    o = (0.55, 0.02, 0.1)
    posed = Posed(pin, r, o)
    rm = np.asarray(r)
    hits = 0
    for _ in range(300):
        p = rng.uniform([-0.003, -0.003, -0.003], [0.003, 0.003, 0.003])
        q = rm @ p + o
        a = pin.query(*p, 0.0015)
        b = posed.query(*q, 0.0015)
        assert len(a) == len(b)
        for ca, cb in zip(a, b, strict=True):
            hits += 1
            assert cb[0] == pytest.approx(ca[0], abs=1e-12)
            assert np.allclose(cb[1:4], rm @ np.asarray(ca[1:4]), atol=1e-12)
    assert hits > 50


def test_moved_femur_places_pins_by_the_pose() -> None:
    """Pin sockets at R p_ct + t of the configured pose; seats along the tilted axes."""
    from dataclasses import replace

    cfg = PlantConfig()
    axes = ((math.sin(0.3), 0.0, math.cos(0.3)), (0.0, 0.0, 1.0), (0.0, -math.sin(0.2),
                                                                   math.cos(0.2)))
    pose = (0.55, 0.03, 0.09, 0.05, -0.1, 0.4)
    cfg = replace(cfg, femur=replace(cfg.femur, pose=pose, pin_axes_ct=axes))
    ws = build_default(cfg)
    r = np.asarray(rotation_zyx(*pose[3:]))
    for pin, c, a in zip(ws.pins, cfg.femur.pins_ct_m, axes, strict=True):
        assert np.allclose(pin.axis_point(), r @ c + pose[:3], atol=1e-12)
        assert np.allclose(pin.axis(), r @ np.asarray(a), atol=1e-12)
        seat = np.asarray(pin.seat_point(0.0015))
        # a ball at the seat touches the cone and nothing deeper
        pen = max(c[0] for c in pin.query(*seat, 0.0015))
        assert abs(pen) < 1e-9


def _penalty_force(prims, p: np.ndarray, r: float) -> np.ndarray:
    """Sum of k_n pen n over the primitives' contacts at sphere centre p (no friction)."""
    f = np.zeros(3)
    for prim in prims:
        for c in prim.query(*p, r):
            f += prim.material.stiffness_n_per_m * c[0] * np.asarray(c[1:4])
    return f


@pytest.mark.parametrize("pose", [(0.0, 0.0, 0.0), (0.25, -0.3, 0.9), (-0.35, 0.1, 2.0)])
def test_tool_solve_stiffness_of_a_ball_in_a_tilted_cone_is_the_force_law_jacobian(
        pose: tuple[float, float, float]) -> None:
    """The tool solve's linearised contact law K (its Newton Jacobian, also the held model)
    equals -dF/dp by central differences of the penalty force of the pin's own queries, for
    the unmoved pin and for tilted ones; the geometric stiffness of the cone's normals turning
    about the pin's axis is the large term near the axis (without it the tilted cases fail)."""
    from plant.config import PlantConfig
    from plant.contact import Material
    from plant.sensors import tool_compliance_flange
    from plant.tool_contact import ToolContact
    from plant.workspace import Workspace

    cfg = PlantConfig()
    f = cfg.femur
    rb = cfg.tool("ball_probe").radius_m
    # no tangential spring: the friction term drops out of K, what is left is geometry
    mat = Material(2.0e6, 0.0, 0.3, 5.0)
    o = np.array([0.55, 0.02, 0.1])
    rot = rotation_zyx(*pose)
    moved = pose != (0.0, 0.0, 0.0)
    pin = Pin("pin", (0.0, 0.0) if moved else (o[0], o[1]), 0.0 if moved else o[2],
              f.pin_radius_m, f.pin_length_m, f.socket_radius_m, f.socket_half_angle_rad, mat)
    prim = Posed(pin, rot, o) if moved else pin
    ws = Workspace()
    ws.add(prim)
    tool = cfg.tool("ball_probe")
    tc = ToolContact(cfg, ws)
    tc.set_tool(tool, tool_compliance_flange(tool, cfg.sensor, cfg.geometry.sensor_offset_m,
                                             tool.offset_m))
    rm = np.asarray(rot)
    worst = 0.0
    for rho_m in (1e-4, 3e-4, 6e-4):
        # the rigid tool point 2 um into the seat (about 2.6 N through the tool's axial
        # compliance), off the axis by rho in the pin's own x-y plane: the tool's bending
        # (2e4 N/m against the cone's 2e6) leaves the ball about rho / 100 off the axis, above
        # the 0.1 um where `plant.contact` clamps the curvature
        local = np.array([rho_m * 0.6, rho_m * 0.8, pin.seat_height(rb) - 2e-6])
        p0 = rm @ local + o
        cands, cutting, _ = tc.candidates(*p0)
        for _ in range(40):  # the quasi-static solve relaxes through its damping term
            tc.forces(1e-3, cands, cutting, 0.0, 0.0, 0.0, *p0, 0.0, 0.0, 0.0)
        lin = tc._lin
        assert lin is not None, "the solve did not settle into its held model"
        k = np.array([lin.k00, lin.k01, lin.k02, lin.k11, lin.k12, lin.k22])
        kmat = np.array([[k[0], k[1], k[2]], [k[1], k[3], k[4]], [k[2], k[4], k[5]]])
        tip = np.array([lin.x_m, lin.y_m, lin.z_m])
        h = 1e-9
        jac = np.column_stack([(_penalty_force([prim], tip + h * e, rb)
                                - _penalty_force([prim], tip - h * e, rb)) / (2 * h)
                               for e in np.eye(3)])
        scale = np.linalg.norm(jac)
        worst = max(worst, float(np.linalg.norm(kmat + jac) / scale))
    assert worst < 1e-6, worst
