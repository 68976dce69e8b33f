"""Scenario files (TOML): a built-in scenario plus seed and configuration overrides.

    scenario = "move"          # the built-in it starts from (required)
    seed = 7                   # optional; --seed wins
    max_sim_s = 120.0          # optional
    [set]                      # optional; nested tables or dotted keys, as --set
    "bus.bitrate" = 500000
    [set.pc.rt]
    latency_std_ns = 50000
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from harness import tomlfile
from harness.errors import UsageError

_KEYS = {"scenario", "seed", "max_sim_s", "set", "description"}


@dataclass(frozen=True)
class ScenarioFile:
    path: Path
    scenario: str
    seed: int | None
    max_sim_s: float | None
    overrides: tuple[tuple[str, Any], ...]


def load(path: Path) -> ScenarioFile:
    """Parse and check a scenario file; any problem is a UsageError naming file and key."""
    data = tomlfile.read(path, "scenario")
    tomlfile.check_keys(str(path), data, _KEYS)
    name = data.get("scenario")
    if not isinstance(name, str):
        raise UsageError(f"{path}: 'scenario' must name a built-in scenario (a string)")
    seed = data.get("seed")
    if seed is not None and (not isinstance(seed, int) or isinstance(seed, bool) or seed < 0):
        raise UsageError(f"{path}: 'seed' must be a non-negative integer, got {seed!r}")
    max_sim = tomlfile.budget_s(str(path), data, None)
    overrides = tomlfile.set_table(str(path), data)
    return ScenarioFile(path, name, seed, max_sim, tuple(overrides))
