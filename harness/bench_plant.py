"""Plant benchmark: wall time to advance 10 s of simulated time sampled like the boards do.

Four boards at 1 kHz with different phases call `advance_to` four times per millisecond at
uneven intervals; the ACCs read two encoders each and the Safety Processor reads the force
sensor once per millisecond.  Free space: arm powered and holding Z against gravity with a slow
theta-1 torque wave.  Contact: the ball probe pressed into a locator pin's socket (20 N).
"""

from __future__ import annotations

import math
import statistics
import time

import numpy as np

from plant import Plant, PlantConfig
from plant import kinematics as K
from plant.config import THETA1, Z

PHASES_NS = (210_000, 470_000, 830_000, 1_000_000)


def _drive(p: Plant, sim_s: float, wave: bool) -> float:
    t_wall = time.perf_counter()
    base = p.t_ns
    for ms in range(round(sim_s * 1000)):
        t0 = base + ms * 1_000_000
        if wave and ms % 18 == 0:   # the PC's 55 Hz set-point rhythm, as an input change
            p.set_amp_input(THETA1, 0.2 * math.sin(ms * 1e-3 * 2.0 * math.pi * 0.5))
        for i, o in enumerate(PHASES_NS):
            p.advance_to(t0 + o)
            if i < 3:
                p.motor_encoder_counts(2 * i % 5)
                p.motor_encoder_counts((2 * i + 1) % 5)
        p.force_sensor_volts()
        for a in range(5):
            p.output_encoder_counts(a)
    return time.perf_counter() - t_wall


def _powered(p: Plant, z_push_n: float) -> None:
    p.set_power(True)
    for a in range(5):
        p.set_amp_enable(a, True)
    zj = p.cfg.joints[Z]
    p.set_amp_input(Z, (p.cfg.gravity_load - z_push_n) / zj.output_torque_per_volt)


def _free(sim_s: float) -> float:
    p = Plant(PlantConfig(), np.random.default_rng(0))
    _powered(p, 0.0)
    return _drive(p, sim_s, wave=True)


def _contact(sim_s: float) -> float:
    cfg = PlantConfig()
    p = Plant(cfg, np.random.default_rng(0))
    pin = p.workspace.pins[0]
    q = K.inverse((pin.cx + 0.0005, pin.cy, pin.z0 + 0.001, 0.3, 0.0), cfg.geometry.l1_m,
                  cfg.geometry.l2_m, cfg.tool("ball_probe").offset_m, 1)
    p.reset_state(q)
    _powered(p, 20.0)
    wall = _drive(p, sim_s, wave=False)
    assert p.truth().contacts, "benchmark contact case lost contact"
    return wall


def bench_plant(sim_s: float = 10.0, repeats: int = 3) -> dict:
    """Median wall seconds to advance `sim_s` of plant time, free space and in contact."""
    free = [_free(sim_s) for _ in range(repeats)]
    contact = [_contact(sim_s) for _ in range(repeats)]
    return {
        "sim_s": sim_s,
        "calls_per_ms": len(PHASES_NS),
        "repeats": repeats,
        "free_space_wall_s": statistics.median(free),
        "contact_wall_s": statistics.median(contact),
        "free_space_rtf": sim_s / statistics.median(free),
        "contact_rtf": sim_s / statistics.median(contact),
    }


if __name__ == "__main__":
    import json
    print(json.dumps(bench_plant(), indent=2))
