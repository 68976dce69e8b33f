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

import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from harness.errors import UsageError

_KEYS = {"scenario", "seed", "max_sim_s", "set", "description"}


@dataclass(frozen=True)
class ScenarioFile:
    path: Path
    scenario: str
    seed: int | None
    max_sim_s: float | None
    overrides: tuple[tuple[str, Any], ...]


def _flatten(prefix: str, table: dict[str, Any], out: list[tuple[str, Any]]) -> None:
    for k, v in table.items():
        key = f"{prefix}.{k}" if prefix else k
        if isinstance(v, dict):
            _flatten(key, v, out)
        else:
            out.append((key, v))


def load(path: Path) -> ScenarioFile:
    """Parse and check a scenario file; any problem is a UsageError naming file and key."""
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise UsageError(f"{path}: no such scenario file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise UsageError(f"{path}: cannot read: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise UsageError(f"{path}: not valid TOML: {exc}") from None
    unknown = sorted(set(data) - _KEYS)
    if unknown:
        raise UsageError(f"{path}: unknown key {unknown[0]!r} (known: {', '.join(sorted(_KEYS))})")
    name = data.get("scenario")
    if not isinstance(name, str):
        raise UsageError(f"{path}: 'scenario' must name a built-in scenario (a string)")
    seed = data.get("seed")
    if seed is not None and (not isinstance(seed, int) or isinstance(seed, bool) or seed < 0):
        raise UsageError(f"{path}: 'seed' must be a non-negative integer, got {seed!r}")
    max_sim = data.get("max_sim_s")
    if max_sim is not None and (not isinstance(max_sim, (int, float)) or max_sim <= 0):
        raise UsageError(f"{path}: 'max_sim_s' must be a positive number, got {max_sim!r}")
    table = data.get("set", {})
    if not isinstance(table, dict):
        raise UsageError(f"{path}: 'set' must be a table")
    overrides: list[tuple[str, Any]] = []
    _flatten("", table, overrides)
    return ScenarioFile(path, name, seed, float(max_sim) if max_sim else None, tuple(overrides))
