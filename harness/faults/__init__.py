"""The fault catalog: every fault type registers by name in one table.

Built-in faults live in the modules of this package; third-party ones arrive through the
`robodoc_emu.faults` entry-point group (each entry point names a `Fault` subclass), as
python-can finds its interfaces.  `robodoc-emu faults` and docs/faults.md list this table.
"""

from __future__ import annotations

import importlib
from importlib.metadata import entry_points

from harness.errors import UsageError
from harness.faults.base import Fault

REGISTRY: dict[str, type[Fault]] = {}
_BUILTIN_MODULES = ("harness.faults.can", "harness.faults.sensors", "harness.faults.boards",
                    "harness.faults.plant")
_loaded = False


def register(cls: type[Fault]) -> type[Fault]:
    """Class decorator: make a fault type known by its `name`."""
    if not cls.name:
        raise ValueError(f"{cls.__name__} has no name")
    if cls.name in REGISTRY and REGISTRY[cls.name] is not cls:
        raise ValueError(f"fault {cls.name!r} registered twice")
    REGISTRY[cls.name] = cls
    return cls


def _load() -> None:
    global _loaded
    if _loaded:
        return
    _loaded = True
    for mod in _BUILTIN_MODULES:
        importlib.import_module(mod)
    for ep in entry_points(group="robodoc_emu.faults"):
        register(ep.load())


def all_faults() -> dict[str, type[Fault]]:
    """The catalog, sorted by name."""
    _load()
    return dict(sorted(REGISTRY.items()))


def get(name: str) -> type[Fault]:
    _load()
    try:
        return REGISTRY[name]
    except KeyError:
        raise UsageError(f"unknown fault {name!r} (see robodoc-emu faults)") from None
