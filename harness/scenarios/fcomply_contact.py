"""`fcomply-contact`: fcomply pressing on the calibration post, for stability studies.

A guarded move to the post (its top from above, or its side horizontally), then fcomply with
`force_n` along the search direction at `gain` for `duration_s`; the metrics are the true
contact force's mean, spread and range over the last `window_s` (a limit cycle shows as a
spread well above the sensor noise).  docs/force-control.md compares the gain where it breaks
into a limit cycle with the discrete-time analysis of the 18.2 ms loop.
"""

from __future__ import annotations

import math
from collections.abc import Generator
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import simpy

from firmware.commands import FComply, GuardedMove, Tare
from harness.scenarios import register
from harness.scenarios.base import Operator, Scenario
from harness.scenarios.point_of_contact import post_geometry
from harness.scenarios.steps import StepFailed, failures, move_to, power_up, run, shut_down


@dataclass(frozen=True)
class ContactParams:
    """surface: "top" (vertical, stiff) or "side" (horizontal, soft); gain: fcomply gain
    along the pressing direction ((m/s)/N); force_n: desired force; duration_s, window_s:
    how long to comply and the final window judged."""

    surface: Literal["top", "side"] = "side"
    gain: float = 5e-5
    force_n: float = 5.0
    duration_s: float = 6.0
    window_s: float = 3.0

    def __post_init__(self) -> None:
        if not 0.0 < self.gain <= 0.1:
            raise ValueError("gain: in (0, 0.1] (m/s)/N")
        if not 0.5 <= self.force_n <= 20.0:
            raise ValueError("force_n: in [0.5, 20] N")
        if not 0.0 < self.window_s < self.duration_s:
            raise ValueError("window_s: in (0, duration_s)")


@register
class FComplyContactScenario(Scenario):
    name = "fcomply-contact"
    summary = ("fcomply pressing on the post at a chosen gain (stability study); metrics: "
               "force mean, spread and range at the end")
    Params = ContactParams

    def script(self, op: Operator) -> Generator[simpy.Event, Any, None]:
        p = self.params
        axis, radius, top = post_geometry(op.system.cfg)
        r = op.system.cfg.plant.tool("ball_probe").radius_m
        try:
            yield from power_up(op)
            if p.surface == "top":
                d = np.array([0.0, 0.0, -1.0])
                start = np.array([axis[0], axis[1], top + r + 0.002])
                yield from move_to(op, (*start, 0.0, 0.0), 0.1)
            else:
                a = math.atan2(axis[1], axis[0])
                d = np.array([math.cos(a), math.sin(a), 0.0])
                s = axis - (radius + r + 0.002) * d[:2]
                yield from move_to(op, (s[0], s[1], top + 0.01, 0.0, 0.0), 0.1)
                yield from move_to(op, (s[0], s[1], top - 0.006, 0.0, 0.0), 0.05)
            yield from run(op, Tare(), 5.0)
            yield from run(op, GuardedMove(tuple(d), 0.001, 1.0, 0.005), 20.0)
            gains = tuple(p.gain if abs(c) > 1e-9 else 0.0 for c in d) + (0.0, 0.0, 0.0)
            op.phase("comply")
            yield from run(op, FComply(force_n=tuple(p.force_n * d) + (0.0, 0.0, 0.0),
                                       gains=gains, deadband=(0.0,) * 6, v_max_m_s=0.01,
                                       duration_s=p.duration_s), p.duration_s + 10.0)
        except StepFailed:
            pass
        yield from shut_down(op)

    def metrics(self, system: Any) -> dict[str, Any]:
        p = self.params
        out: dict[str, Any] = {"failures": failures(system)}
        t0 = next((e.t_ns for e in system.events.events
                   if e.kind == "phase" and e.details["name"] == "comply"), None)
        if t0 is None:
            return out
        t, f = system.probes.series("truth.force_n")
        end = t0 + round(p.duration_s * 1e9)
        sel = (t > end - round(p.window_s * 1e9)) & (t <= end)
        x = f[sel]
        out.update(force_mean_n=float(x.mean()), force_std_n=float(x.std()),
                   force_min_n=float(x.min()), force_max_n=float(x.max()))
        return out
