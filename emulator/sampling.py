"""Readers the system wires in at the boards' instants (emulator/system.py): the DPM's clock
and the ground-truth sampler.

They run about 1.3 million and 170,000 times in `full` (every DPM access, every ACC1 servo
tick); compiled (pyproject `[tool.robodoc-emulator] compiled`) a call costs a fraction of an
interpreted closure's, whose frame was most of the work.
"""

from __future__ import annotations

from typing import cast

import simpy

from emulator.boards.base import PlantClock
from emulator.probes import ProbeRecorder
from emulator.sched import SimClock


class SimNow:
    """SimPy's clock as a callable: the current instant in integer nanoseconds."""

    def __init__(self, env: simpy.Environment) -> None:
        self._sim = cast(SimClock, env)

    def __call__(self) -> int:
        return self._sim._now


class TruthSampler:
    """Records the plant's ground truth (`Plant.probe()`, one series per name) at every
    `every`-th call: a tick hook of ACC1's servo timer, so no extra events and no extra plant
    steps (the plant is already at that instant for the servo).  The series are created at
    the first sample."""

    def __init__(self, env: simpy.Environment, plant: PlantClock, probes: ProbeRecorder,
                 names: tuple[str, ...], every: int) -> None:
        self._sim = cast(SimClock, env)
        self._plant = plant
        self._probes = probes
        self._names = names
        self._every = every
        self._count = 0
        self._series: list[tuple[list[int], list[float]]] = []  # (times, values) per name

    def __call__(self) -> None:
        self._count += 1
        if self._count % self._every:
            return
        series = self._series
        if not series:
            for name in self._names:
                series.append(self._probes.channel(name))
        t = self._sim._now
        for (times, values), value in zip(series, self._plant.sync().probe(), strict=True):
            times.append(t)
            values.append(float(value))
