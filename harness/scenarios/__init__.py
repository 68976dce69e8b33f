"""Scenario registry: built-in scenarios register by name; third-party ones arrive through the
`robodoc_emu.scenarios` entry-point group (each entry point names a Scenario subclass)."""

from __future__ import annotations

from harness.registry import Registry
from harness.scenarios.base import Scenario

_BUILTIN_MODULES = ("harness.scenarios.move", "harness.scenarios.mill", "harness.scenarios.full",
                    "harness.scenarios.obstacle", "harness.scenarios.jog", "harness.scenarios.loop",
                    "harness.scenarios.point_of_contact", "harness.scenarios.cylinder_centre",
                    "harness.scenarios.calibration", "harness.scenarios.pin_registration",
                    "harness.scenarios.guide", "harness.scenarios.fcomply_contact",
                    "harness.scenarios.contact_hold")
_SCENARIOS: Registry[type[Scenario]] = Registry(
    "scenario", "robodoc_emu.scenarios", _BUILTIN_MODULES,
    lambda name, known: f"unknown scenario {name!r} (known: {', '.join(known)})")
REGISTRY = _SCENARIOS.table
register = _SCENARIOS.register   # class decorator: make a scenario known by its `name`


def all_scenarios() -> dict[str, type[Scenario]]:
    """Every scenario, sorted by name."""
    return _SCENARIOS.all()


def get(name: str) -> type[Scenario]:
    """The scenario called `name` (UsageError if there is none)."""
    return _SCENARIOS.get(name)


DEFAULT_SCENARIO = "move"  # until the full procedure exists
