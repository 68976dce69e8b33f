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
