"""Campaign files (TOML) and the plan they expand to.

    name = "example"                 # optional, for reports
    scenarios = ["move"]             # or scenario = "move"
    seeds = [0, 1]                   # or seeds = { start = 0, count = 2 }; default [0]
    max_sim_s = 120.0                # optional budget per run
    triggers = ["phase=lines+1"]     # default trigger instants of every fault (optional)
    [set]                            # optional configuration overrides of every run
    "pc.rt.latency_std_ns" = 20000

    [[faults]]                       # one table per fault type studied
    type = "encoder.offset"
    params = { axis = "z" }          # fixed parameters
    grid = { counts = [200, 2000] }  # every combination of these values
    random = { n = 3, counts = [100, 5000] }  # or n random samples within ranges
    triggers = ["t=1.0", "phase=lines"]        # overrides the default triggers
    for_s = 0.5                      # optional duration (default: permanent)

The plan is scenarios x faults x (grid or samples) x triggers x seeds, preceded by one golden
(fault-free) run per scenario and seed.  Every run has a stable id derived from what it runs,
so a resumed or extended campaign recognises the runs it already has.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from harness import tomlfile
from harness.config import apply_overrides
from harness.errors import UsageError
from harness.faults import get as get_fault
from harness.faults.spec import make_spec, parse_trigger
from harness.run import RunSpec, check_faults
from harness.scenarios import get as get_scenario

_TOP = {"name", "description", "scenario", "scenarios", "seeds", "max_sim_s", "triggers",
        "set", "faults"}
DEFAULT_BUDGET_S = 600.0   # max_sim_s of a run when the file gives none
_FAULT = {"type", "params", "grid", "random", "triggers", "for_s"}


@dataclass(frozen=True)
class PlannedRun:
    """One run of a campaign: its stable id, what it runs, and its golden run's id."""

    run_id: str
    spec: RunSpec
    golden_id: str | None  # None: this is a golden run

    @property
    def fault_type(self) -> str:
        return self.spec.faults[0].partition(":")[0].partition("@")[0] if self.spec.faults \
            else "golden"


@dataclass(frozen=True)
class Campaign:
    path: Path
    name: str
    runs: tuple[PlannedRun, ...]


def run_id(spec: RunSpec) -> str:
    """Stable id: the fault type, scenario, seed and a digest of everything that determines the
    run (so equal runs in two campaign files get the same id)."""
    blob = json.dumps([spec.scenario, spec.seed, [list(o) for o in spec.overrides],
                       list(spec.faults), spec.max_sim_s], sort_keys=True, default=str)
    digest = hashlib.sha1(blob.encode()).hexdigest()[:8]
    kind = spec.faults[0].partition(":")[0].partition("@")[0] if spec.faults else "golden"
    return f"{spec.scenario}-s{spec.seed}-{kind}-{digest}"


def grid_points(grid: dict[str, Sequence[Any]]) -> list[dict[str, Any]]:
    """Every combination of the grid's values, one dict per point: the last key varies
    fastest (campaign parameter grids and jitter sweeps expand the same way)."""
    keys = list(grid)
    return [dict(zip(keys, combo, strict=True))
            for combo in itertools.product(*(grid[k] for k in keys))]


def _seeds(where: str, value: Any) -> list[int]:
    if isinstance(value, dict):
        unknown = sorted(set(value) - {"start", "count"})
        if unknown:
            raise UsageError(f"{where}: seeds.{unknown[0]}: unknown key (start, count)")
        start, count = value.get("start", 0), value.get("count")
        if not isinstance(start, int) or not isinstance(count, int) or start < 0 or count < 1:
            raise UsageError(f"{where}: seeds: start >= 0 and count >= 1 integers")
        return list(range(start, start + count))
    if not isinstance(value, list) or not value:
        raise UsageError(f"{where}: seeds: a non-empty list of integers or {{start, count}}")
    for s in value:
        if not isinstance(s, int) or isinstance(s, bool) or s < 0:
            raise UsageError(f"{where}: seeds: {s!r} is not a non-negative integer")
    return list(dict.fromkeys(value))


def _str_list(where: str, key: str, value: Any) -> list[str]:
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list) or not value or not all(isinstance(v, str) for v in value):
        raise UsageError(f"{where}: {key}: a non-empty list of strings")
    return value


def _param_sets(where: str, entry: dict[str, Any], ftype: str) -> list[dict[str, Any]]:
    fixed = entry.get("params", {})
    grid = entry.get("grid", {})
    rand = entry.get("random")
    for key, table in (("params", fixed), ("grid", grid)):
        if not isinstance(table, dict):
            raise UsageError(f"{where}.{key}: must be a table")
    if grid and rand is not None:
        raise UsageError(f"{where}: grid and random are exclusive")
    known = {p.name: p for p in get_fault(ftype).params()}
    for key in (*fixed, *grid):
        if key not in known:
            raise UsageError(f"{where}: fault {ftype} has no parameter {key!r} "
                             f"(known: {', '.join(known) or 'none'})")
    if grid:
        for k, vals in grid.items():
            if not isinstance(vals, list) or not vals:
                raise UsageError(f"{where}.grid.{k}: empty grid (a non-empty list of values)")
        return [{**fixed, **point} for point in grid_points(grid)]
    if rand is not None:
        if not isinstance(rand, dict) or not isinstance(rand.get("n"), int) or rand["n"] < 1:
            raise UsageError(f"{where}.random.n: a positive integer number of samples")
        ranges = {k: v for k, v in rand.items() if k not in ("n", "seed")}
        if not ranges:
            raise UsageError(f"{where}.random: name at least one parameter range")
        rng = np.random.default_rng(rand.get("seed", 0))
        out = []
        for _ in range(rand["n"]):
            sample = dict(fixed)
            for k, rg in ranges.items():
                if k not in known:
                    raise UsageError(f"{where}.random: fault {ftype} has no parameter {k!r}")
                ok = (isinstance(rg, list) and len(rg) == 2
                      and all(isinstance(x, (int, float)) for x in rg) and rg[0] <= rg[1])
                if not ok:
                    raise UsageError(f"{where}.random.{k}: a range [low, high]")
                if known[k].type is int:
                    sample[k] = int(rng.integers(rg[0], rg[1], endpoint=True))
                else:
                    sample[k] = float(rng.uniform(rg[0], rg[1]))
            out.append(sample)
        return out
    return [dict(fixed)]


def load(path: Path) -> Campaign:
    """Parse, check and expand a campaign file; any problem is a UsageError naming the key."""
    where = str(path)
    data = tomlfile.read(path, "campaign")
    tomlfile.check_keys(where, data, _TOP)
    if "scenario" in data and "scenarios" in data:
        raise UsageError(f"{where}: give scenario or scenarios, not both")
    scenarios = _str_list(where, "scenarios", data.get("scenarios", data.get("scenario", [])))
    for name in scenarios:
        try:
            get_scenario(name)
        except UsageError as exc:
            raise UsageError(f"{where}: scenarios: {exc}") from None
    seeds = _seeds(where, data.get("seeds", [0]))
    max_sim = tomlfile.budget_s(where, data, DEFAULT_BUDGET_S)
    flat = tomlfile.set_table(where, data)
    from emulator.config import SystemConfig

    try:
        apply_overrides(SystemConfig(), dict(flat))
    except UsageError as exc:
        raise UsageError(f"{where}: [set] {exc}") from None
    overrides = tuple(flat)
    default_triggers = data.get("triggers")
    faults = data.get("faults")
    if not isinstance(faults, list) or not faults or not all(isinstance(f, dict) for f in faults):
        raise UsageError(f"{where}: faults: at least one [[faults]] table")
    fault_texts: list[str] = []
    for i, entry in enumerate(faults):
        fw = f"{where}: faults[{i}]"
        tomlfile.check_keys(fw, entry, _FAULT)
        ftype = entry.get("type")
        if not isinstance(ftype, str):
            raise UsageError(f"{fw}.type: the fault type's name (see robodoc-emu faults)")
        try:
            get_fault(ftype)
        except UsageError as exc:
            raise UsageError(f"{fw}.type: {exc}") from None
        trig_list = entry.get("triggers", default_triggers)
        if trig_list is None:
            raise UsageError(f"{fw}.triggers: none given (here or at the top level)")
        trig_list = _str_list(fw, "triggers", trig_list)
        for_s = entry.get("for_s")
        if for_s is not None and (not isinstance(for_s, (int, float)) or for_s <= 0):
            raise UsageError(f"{fw}.for_s: a positive number of seconds")
        for params in _param_sets(fw, entry, ftype):
            for t in trig_list:
                text = t if for_s is None else f"{t},for={for_s:g}"
                trig = parse_trigger(text, f"{fw}.triggers {t!r}")
                fs = make_spec(ftype, params, trig, fw)
                fault_texts.append(fs.text())
    runs: list[PlannedRun] = []
    golden: list[PlannedRun] = []
    for name in scenarios:
        scen = get_scenario(name)()
        for seed in seeds:
            g = RunSpec(name, seed, overrides, (), float(max_sim))
            gid = run_id(g)
            golden.append(PlannedRun(gid, g, None))
            for text in fault_texts:
                spec = RunSpec(name, seed, overrides, (text,), float(max_sim))
                check_faults(scen, spec, f"{where}: faults")
                runs.append(PlannedRun(run_id(spec), spec, gid))
    plan = golden + runs
    if len({r.run_id for r in plan}) != len(plan):
        dup = [r.run_id for r in plan]
        first = next(x for x in dup if dup.count(x) > 1)
        raise UsageError(f"{where}: the plan has the same run twice ({first}): remove the "
                         "repeated fault, trigger or seed")
    return Campaign(path, str(data.get("name", path.stem)), tuple(plan))
