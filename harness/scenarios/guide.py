"""`guide`: the surgeon leads the tool (paper section 4) with the nonlinear gain of 4.2.

The surgeon's hand pushes the tool tip with a steady force (plant hand model), the PC runs
fcomply with zero desired force in the world frame: a light pull, a heavy pull, then a force
inside the deadband held for a while.  Speeds and drift are measured on the plant's true tip.
"""

from __future__ import annotations

from collections.abc import Generator
from dataclasses import dataclass
from typing import Any

import numpy as np
import simpy

from firmware.commands import FComply, Tare
from harness.scenarios import register
from harness.scenarios.base import Operator, Scenario
from harness.scenarios.steps import StepFailed, failures, move_to, power_up, run, shut_down

LBF_N = 4.4482216152605


@dataclass(frozen=True)
class GuideParams:
    """gain: K of section 4.2 ((m/s)/N); max_force_n (about 8 lbf) and deadband_n (0.05 lbf);
    light_n / heavy_n: the two pulls (N, along +y), each pull_s long; rest_n: a force inside
    the deadband held rest_s; nonlinear: false for the linear gain of section 4.1."""

    gain: float = 2e-3
    max_force_n: float = 8.0 * LBF_N
    deadband_n: float = 0.05 * LBF_N
    light_n: float = 1.0
    heavy_n: float = 30.0
    pull_s: float = 1.5
    rest_n: float = 0.15
    rest_s: float = 10.0
    nonlinear: bool = True

    def __post_init__(self) -> None:
        if not 0.0 < self.gain <= 0.01:
            raise ValueError("gain: in (0, 0.01] (m/s)/N")
        if not 0.0 < self.heavy_n < 40.0 or not 0.0 < self.light_n < self.heavy_n:
            raise ValueError("light_n < heavy_n < 40 N (the pause threshold is 44.5 N)")
        if self.rest_n < 0.0 or self.pull_s <= 0.2 or self.rest_s <= 0.0:
            raise ValueError("rest_n >= 0, pull_s > 0.2 s, rest_s > 0")


START = (0.40, -0.22, 0.25, 0.0, 0.0)


@register
class GuideScenario(Scenario):
    name = "guide"
    summary = ("force-controlled guiding by the surgeon's hand (paper 4), nonlinear gain; "
               "metrics: speeds of a light and a heavy pull, drift inside the deadband")
    Params = GuideParams

    def script(self, op: Operator) -> Generator[simpy.Event, Any, None]:
        p = self.params
        try:
            yield from power_up(op)
            yield from move_to(op, START, 0.1)
            yield from run(op, Tare(), 5.0)
            for name, f, dur in (("light", p.light_n, p.pull_s), ("heavy", p.heavy_n, p.pull_s),
                                 ("rest", p.rest_n, p.rest_s)):
                g = p.gain
                op.command(FComply(gains=(g, g, g, 0.0, 0.0, 0.0),
                                   deadband=(p.deadband_n,) * 3 + (0.0,) * 3,
                                   v_max_m_s=0.1, duration_s=dur + 0.5, nonlinear=p.nonlinear,
                                   max_force_n=p.max_force_n))
                yield from op.wait_event("verb_start", "PC", 2.0)
                op.phase(f"push_{name}")
                op.hand_push((0.0, f, 0.0))
                yield op.wait(dur)
                op.phase(f"release_{name}")
                op.hand_push((0.0, 0.0, 0.0))
                yield from op.wait_event(("verb_done", "verb_failed"), "PC", 5.0)
        except StepFailed:
            pass
        op.hand_push((0.0, 0.0, 0.0))
        yield from shut_down(op)

    def metrics(self, system: Any) -> dict[str, Any]:
        t, y = system.probes.series("truth.tip_y_m")
        _, x = system.probes.series("truth.tip_x_m")
        _, z = system.probes.series("truth.tip_z_m")
        tip = np.column_stack([x, y, z])
        marks = {e.details["name"]: e.t_ns for e in system.events.events if e.kind == "phase"}
        out: dict[str, Any] = {"failures": failures(system)}
        for name in ("light", "heavy"):
            t0, t1 = marks.get(f"push_{name}"), marks.get(f"release_{name}")
            if t0 is None or t1 is None:
                continue
            # the steady part of the pull: its second half
            sel = (t >= (t0 + t1) // 2) & (t <= t1)
            if sel.sum() > 2:
                d = np.linalg.norm(tip[sel][-1] - tip[sel][0])
                out[f"speed_{name}_mm_s"] = float(d / ((t[sel][-1] - t[sel][0]) * 1e-9) * 1e3)
        if "speed_light_mm_s" in out and "speed_heavy_mm_s" in out:
            out["speed_ratio"] = out["speed_heavy_mm_s"] / max(out["speed_light_mm_s"], 1e-12)
        t0, t1 = marks.get("push_rest"), marks.get("release_rest")
        if t0 is not None and t1 is not None:
            sel = (t >= t0) & (t <= t1)
            out["deadband_drift_mm"] = float(np.max(np.linalg.norm(
                tip[sel] - tip[sel][0], axis=1)) * 1e3)
            out["deadband_hold_s"] = (t1 - t0) * 1e-9
        return out
