"""The stiffness at the burr in the milling pose, from the plant's ground truth, against the
`mill.tool_stiffness_n_per_m` default the warp derives its gains from: per base axis the
default must be at least the true stiffness (a stiffer k only slows the tool; a softer one
breaks k T v R <= 1), statically and at half the force loop's rate, and the axes must be
told apart (lateral against vertical: the reason for a stiffness per direction)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from emulator.config import SystemConfig
from emulator.system import build_system
from firmware.milling import MillSettings
from harness.scenarios import steps
from harness.scenarios.base import Operator
from harness.scenarios.mill import YAW_RAD, MillScenario, base_path

FORCE_N = 10.0
LOOP_HZ = 1.0 / (2.0 * 0.0182)  # period-2 oscillation of the 18.2 ms force loop


@pytest.fixture(scope="module")
def measured():
    """Per axis: static stiffness (1 s after a FORCE_N step) and the stiffness at LOOP_HZ
    (force amplitude over the fitted displacement amplitude), N/m."""
    cfg = MillScenario().configure(SystemConfig())
    system = build_system(cfg, 0)
    op = Operator(system)
    rec: list[tuple[int, float, float, float]] = []
    wave: dict[str, object] = {"axis": None, "t0": 0}

    def tick() -> None:
        plant = system.plant_clock.sync()
        if wave["axis"] is not None:
            s = math.sin(2.0 * math.pi * LOOP_HZ * (system.env.now - wave["t0"]) * 1e-9)
            f = [0.0, 0.0, 0.0]
            f[wave["axis"]] = FORCE_N * s
            plant.set_tool_force(tuple(f))
        rec.append((system.env.now, *plant.truth().tip_m))

    system.accs[0].tick_hooks.append(tick)
    marks: list[tuple[str, int, int]] = []
    start = tuple(float(v) for v in base_path(cfg)[0])

    def script(op):
        yield from steps.power_up(op)
        yield from steps.move_to(op, (*start, YAW_RAD, 0.0), 0.1)
        yield op.wait(0.5)
        for axis in range(3):
            f = [0.0, 0.0, 0.0]
            f[axis] = FORCE_N
            marks.append(("step", axis, system.env.now))
            system.plant_clock.sync().set_tool_force(tuple(f))
            yield op.wait(1.0)
            system.plant_clock.sync().set_tool_force((0.0, 0.0, 0.0))
            yield op.wait(0.6)
        for axis in range(3):
            wave.update(axis=axis, t0=system.env.now)
            marks.append(("wave", axis, system.env.now))
            yield op.wait(1.0)
            wave["axis"] = None
            system.plant_clock.sync().set_tool_force((0.0, 0.0, 0.0))
            yield op.wait(0.6)

    system.env.run(until=system.env.process(script(op)))
    r = np.array(rec, dtype=float)
    t, tip = r[:, 0], r[:, 1:]
    out: dict[str, list[float]] = {"step": [0.0] * 3, "wave": [0.0] * 3}
    for kind, axis, t0 in marks:
        if kind == "step":
            before = tip[(t < t0) & (t > t0 - 2e8), axis].mean()
            after = tip[(t > t0 + 0.8e9) & (t < t0 + 1.0e9), axis].mean()
            out["step"][axis] = FORCE_N / abs(after - before)
        else:
            sel = (t > t0 + 0.4e9) & (t < t0 + 1.0e9)
            w = 2.0 * math.pi * LOOP_HZ * (t[sel] - t0) * 1e-9
            a = np.column_stack([np.sin(w), np.cos(w), np.ones_like(w)])
            c, *_ = np.linalg.lstsq(a, tip[sel, axis], rcond=None)
            out["wave"][axis] = FORCE_N / math.hypot(c[0], c[1])
    return out


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["step", "wave"])
def test_default_stiffness_is_at_least_the_true_one_per_axis(measured, kind):
    k_set = MillSettings().tool_stiffness_n_per_m
    for axis, k_true in enumerate(measured[kind]):
        assert k_true <= k_set[axis], ("xyz"[axis], kind, k_true, k_set[axis])
        assert k_true >= 0.3 * k_set[axis], ("xyz"[axis], kind, k_true)  # not far off


@pytest.mark.slow
def test_the_arm_is_far_stiffer_vertically_than_across(measured):
    kx, ky, kz = measured["step"]
    assert kz > 10.0 * max(kx, ky)
