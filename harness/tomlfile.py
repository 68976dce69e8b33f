"""Reading the project's TOML files (scenario files, campaigns, jitter studies): one place for
the file errors, the unknown-key check, the `[set]` table of overrides and the run budget.

Every problem is a UsageError that starts with the file and names the key.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from harness.errors import UsageError


def read(path: Path, what: str) -> dict[str, Any]:
    """The parsed TOML of `path`, a `what` file ("campaign", "scenario" ...)."""
    try:
        return tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise UsageError(f"{path}: no such {what} file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise UsageError(f"{path}: cannot read: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise UsageError(f"{path}: not valid TOML: {exc}") from None


def check_keys(where: str, table: dict[str, Any], known: set[str]) -> None:
    """An unknown key of `table` is an error naming it and the known ones."""
    unknown = sorted(set(table) - known)
    if unknown:
        raise UsageError(f"{where}: unknown key {unknown[0]!r} (known: {', '.join(sorted(known))})")


def flatten(table: dict[str, Any], prefix: str = "") -> list[tuple[str, Any]]:
    """The leaves of nested tables as (dotted key, value), in the file's order."""
    out: list[tuple[str, Any]] = []
    for k, v in table.items():
        key = f"{prefix}.{k}" if prefix else k
        if isinstance(v, dict):
            out.extend(flatten(v, key))
        else:
            out.append((key, v))
    return out


def set_table(where: str, data: dict[str, Any]) -> list[tuple[str, Any]]:
    """The `[set]` table's overrides (nested tables or dotted keys, as --set), flattened."""
    table = data.get("set", {})
    if not isinstance(table, dict):
        raise UsageError(f"{where}: set: must be a table")
    return flatten(table)


def budget_s(where: str, data: dict[str, Any], default: float | None) -> float | None:
    """`max_sim_s`, a positive number of simulated seconds (`default` when absent)."""
    value = data.get("max_sim_s", default)
    if value is None:
        return None
    if not isinstance(value, (int, float)) or isinstance(value, bool) or value <= 0:
        raise UsageError(f"{where}: max_sim_s: a positive number of seconds, got {value!r}")
    return float(value)
