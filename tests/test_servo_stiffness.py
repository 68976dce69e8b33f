"""The pitch servo's disturbance rejection, measured on the whole system: a step force at the
tool point, the motor shaft's yield from the plant's ground truth, against the closed form of
the pole-placement design of docs/firmware.md.

With the gains of J s^3 + Kd s^2 + Kp s + Ki = J (s + w)^3 (damping 1, integrator pole ratio
1), a load moment step M on a rigid inertia J gives the position
X(s) = -(M / s) s / (J (s + w)^3), i.e. x(t) = -(M / J) t^2 exp(-w t) / 2: it peaks at
t = 2 / w with 2 exp(-2) M / (J w^2) and returns to zero (integral action)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from emulator.config import SystemConfig
from emulator.system import build_system
from harness.config import apply_overrides
from harness.scenarios import steps
from harness.scenarios.base import Operator

PITCH = 4
FORCE_N = 10.0  # along base y: at the arm's initial yaw (pi/2) the pitch moves the tip along y


def _step_response(cfg: SystemConfig) -> tuple[float, float, float]:
    """(load moment M on the pitch [N m], peak motor-side yield [rad], yield at the end [rad])
    of a FORCE_N step held 0.6 s on the powered, servoing robot at rest."""
    system = build_system(cfg, 0)
    op = Operator(system)
    rec: list[tuple[int, float, float]] = []

    def sample() -> None:
        tr = system.truth()
        rec.append((system.env.now, tr.motor_q[PITCH], tr.motor_torque[PITCH]))

    system.accs[2].tick_hooks.append(sample)  # ACC3 drives the pitch: its servo ticks
    t_on: list[int] = []

    def script(op: Operator):
        yield from steps.power_up(op)
        yield op.wait(0.5)
        t_on.append(system.env.now)
        system.plant_clock.sync().set_tool_force((0.0, FORCE_N, 0.0))
        yield op.wait(0.6)

    system.env.run(until=system.env.process(script(op)))
    t = np.array([r[0] for r in rec])
    q = np.array([r[1] for r in rec])
    tq = np.array([r[2] for r in rec])
    before = (t < t_on[0]) & (t > t_on[0] - 100_000_000)
    after = t > t[-1] - 100_000_000
    moment = float(tq[after].mean() - tq[before].mean())  # what the servo ends up supplying
    dev = q[t >= t_on[0]] - q[before].mean()
    return moment, float(np.max(np.abs(dev))), float(abs(dev[-20:]).mean())


@pytest.mark.parametrize("bandwidth_hz", [8.0, 20.0])
def test_pitch_yield_under_a_load_step_matches_the_pole_placement_closed_form(bandwidth_hz):
    cfg = apply_overrides(SystemConfig(), {"servo.pitch.bandwidth_hz": bandwidth_hz})
    moment, peak, end = _step_response(cfg)
    assert abs(moment) > 1.5  # the force loads the pitch (about F x 0.25 m of lever)
    j = next(c.inertia for c in cfg.acc_firmware(2).channels if c.name == "pitch")
    w = 2.0 * math.pi * bandwidth_hz
    predicted = 2.0 * math.exp(-2.0) * abs(moment) / (j * w * w)
    assert peak == pytest.approx(predicted, rel=0.15)
    # Integral action: the motor shaft comes back (within a few encoder counts).
    counts = cfg.plant.joints[PITCH].motor_counts_per_unit
    assert end < 3.0 / counts


def test_default_pitch_servo_yields_no_more_than_the_structure_it_drives():
    """The commissioning criterion of docs/firmware.md: under a load step the pitch servo's
    peak yield is at most the static yield of the compliances behind it (the pitch joint and
    the force sensor's bending, in series), so the burr's deflection is the mechanics'."""
    cfg = SystemConfig()
    moment, peak, _ = _step_response(cfg)
    structure = abs(moment) * (1.0 / cfg.plant.joints[PITCH].stiffness
                               + 1.0 / cfg.plant.sensor.stiffness[4])
    assert peak <= structure, (peak, structure)
