"""Jitter-study files (TOML) and the plan they expand to.

    name = "rt-jitter"                # optional, for reports
    scenario = "contact-hold"
    seeds = [0, 1]                    # or { start = 0, count = 2 }; default [0]
    max_sim_s = 60.0                  # optional budget per run
    unstable_rms_n = 1.0              # optional: a point whose seed-mean force oscillation
                                      # RMS exceeds this has lost stability (reported)
    [set]                             # overrides of every run (configuration or scenario.*)
    "pc.rt.latency_model" = "uniform"

    [[sweep]]                         # one or two tables: the swept timing parameters
    key = "pc.rt.latency_width_ns"    # any key of the configuration tree (--set syntax)
    values = [0, 5e6, 10e6, 20e6]
    label = "RT latency width"        # axis label of the figures
    unit = "ms"                       # unit shown, and
    scale = 1e-6                      # value * scale is shown in that unit

The plan is the grid of the sweeps' values x seeds: one fault-free run per point and seed,
each with a stable id (the campaign runner's), so a point's runs are replayable by their seed.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from harness import tomlfile
from harness.campaign.plan import (
    DEFAULT_BUDGET_S,
    Campaign,
    PlannedRun,
    _seeds,
    grid_points,
    run_id,
)
from harness.errors import UsageError
from harness.run import RunSpec, configure
from harness.scenarios import get as get_scenario

_TOP = {"name", "description", "scenario", "seeds", "max_sim_s", "set", "sweep",
        "unstable_rms_n"}
_SWEEP = {"key", "values", "label", "unit", "scale"}


@dataclass(frozen=True)
class Sweep:
    """One swept parameter: its key, values, and how figures show it (value * scale, unit)."""

    key: str
    values: tuple[Any, ...]
    label: str
    unit: str
    scale: float

    def shown(self, value: Any) -> float:
        return float(value) * self.scale


@dataclass(frozen=True)
class Point:
    """One grid point: its index, the swept values, and the planned runs (one per seed)."""

    index: int
    values: tuple[Any, ...]
    runs: tuple[PlannedRun, ...]


@dataclass(frozen=True)
class Study:
    path: Path
    name: str
    scenario: str
    seeds: tuple[int, ...]
    sweeps: tuple[Sweep, ...]
    points: tuple[Point, ...]
    unstable_rms_n: float | None = None

    def campaign(self) -> Campaign:
        """The plan as a campaign of golden (fault-free) runs, for the campaign runner."""
        return Campaign(self.path, self.name, tuple(r for p in self.points for r in p.runs))


def _sweep(where: str, i: int, entry: Any) -> Sweep:
    sw = f"{where}: sweep[{i}]"
    if not isinstance(entry, dict):
        raise UsageError(f"{sw}: must be a table")
    tomlfile.check_keys(sw, entry, _SWEEP)
    key = entry.get("key")
    if not isinstance(key, str) or not key:
        raise UsageError(f"{sw}.key: the configuration key to sweep, e.g. pc.rt.latency_std_ns")
    values = entry.get("values")
    if not isinstance(values, list) or not values:
        raise UsageError(f"{sw}.values: a non-empty list")
    if len(set(map(str, values))) != len(values):
        raise UsageError(f"{sw}.values: a value is repeated")
    scale = entry.get("scale", 1.0)
    if not isinstance(scale, (int, float)) or isinstance(scale, bool) or scale <= 0:
        raise UsageError(f"{sw}.scale: a positive number")
    try:
        [float(v) for v in values]
    except (TypeError, ValueError):
        raise UsageError(f"{sw}.values: numbers only (figures plot them)") from None
    return Sweep(key, tuple(values), str(entry.get("label", key)), str(entry.get("unit", "")),
                 float(scale))


def load(path: Path) -> Study:
    """Parse, check and expand a study file; any problem is a UsageError naming the key."""
    where = str(path)
    data = tomlfile.read(path, "study")
    tomlfile.check_keys(where, data, _TOP)
    scenario = data.get("scenario")
    if not isinstance(scenario, str):
        raise UsageError(f"{where}: scenario: the scenario's name (see robodoc-emu scenarios)")
    try:
        get_scenario(scenario)
    except UsageError as exc:
        raise UsageError(f"{where}: scenario: {exc}") from None
    seeds = tuple(_seeds(where, data.get("seeds", [0])))
    max_sim = tomlfile.budget_s(where, data, DEFAULT_BUDGET_S)
    base = tomlfile.set_table(where, data)
    raw = data.get("sweep")
    if not isinstance(raw, list) or not 1 <= len(raw) <= 2:
        raise UsageError(f"{where}: sweep: one or two [[sweep]] tables")
    sweeps = tuple(_sweep(where, i, e) for i, e in enumerate(raw))
    if len({s.key for s in sweeps}) != len(sweeps):
        raise UsageError(f"{where}: sweep: the two sweeps have the same key")
    swept = {s.key for s in sweeps}
    base = [(k, v) for k, v in base if k not in swept]  # a sweep overrides [set]
    points = []
    for i, point in enumerate(grid_points({s.key: s.values for s in sweeps})):
        combo = tuple(point[s.key] for s in sweeps)
        overrides = (*base, *((s.key, v) for s, v in zip(sweeps, combo, strict=True)))
        runs = []
        for seed in seeds:
            spec = RunSpec(scenario, seed, tuple(overrides), (), float(max_sim))
            try:
                configure(spec)  # every point validated before anything runs
            except UsageError as exc:
                shown = ", ".join(f"{s.key}={v}" for s, v in zip(sweeps, combo, strict=True))
                raise UsageError(f"{where}: point {shown}: {exc}") from None
            runs.append(PlannedRun(run_id(spec), spec, None))
        points.append(Point(i, tuple(combo), tuple(runs)))
    limit = data.get("unstable_rms_n")
    if limit is not None and (not isinstance(limit, (int, float)) or isinstance(limit, bool)
                              or limit <= 0):
        raise UsageError(f"{where}: unstable_rms_n: a positive force in N")
    return Study(path, str(data.get("name", path.stem)), scenario, seeds, sweeps,
                 tuple(points), None if limit is None else float(limit))
