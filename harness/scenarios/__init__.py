"""Scenario registry: built-in scenarios register by name; third-party ones arrive through the
`robodoc_emu.scenarios` entry-point group (each entry point names a Scenario subclass)."""

from __future__ import annotations

import importlib
from importlib.metadata import entry_points

from harness.errors import UsageError
from harness.scenarios.base import Scenario

REGISTRY: dict[str, type[Scenario]] = {}
_BUILTIN_MODULES = ("harness.scenarios.move", "harness.scenarios.mill", "harness.scenarios.full",
                    "harness.scenarios.obstacle", "harness.scenarios.jog", "harness.scenarios.loop",
                    "harness.scenarios.point_of_contact", "harness.scenarios.cylinder_centre",
                    "harness.scenarios.calibration", "harness.scenarios.pin_registration",
                    "harness.scenarios.guide", "harness.scenarios.fcomply_contact",
                    "harness.scenarios.contact_hold")
_loaded = False


def register(cls: type[Scenario]) -> type[Scenario]:
    """Class decorator: make a scenario known by its `name`."""
    if cls.name in REGISTRY and REGISTRY[cls.name] is not cls:
        raise ValueError(f"scenario {cls.name!r} registered twice")
    REGISTRY[cls.name] = cls
    return cls


def _load() -> None:
    global _loaded
    if _loaded:
        return
    _loaded = True
    for mod in _BUILTIN_MODULES:
        importlib.import_module(mod)
    for ep in entry_points(group="robodoc_emu.scenarios"):
        register(ep.load())


def all_scenarios() -> dict[str, type[Scenario]]:
    _load()
    return dict(sorted(REGISTRY.items()))


def get(name: str) -> type[Scenario]:
    _load()
    try:
        return REGISTRY[name]
    except KeyError:
        raise UsageError(f"unknown scenario {name!r} (known: {', '.join(sorted(REGISTRY))})") \
            from None


DEFAULT_SCENARIO = "full"  # the procedure of the paper's section 1.1
