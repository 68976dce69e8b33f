"""The fault catalog: every fault type registers by name in one table.

Built-in faults live in the modules of this package; third-party ones arrive through the
`robodoc_emu.faults` entry-point group (each entry point names a `Fault` subclass), as
python-can finds its interfaces.  `robodoc-emu faults` and docs/faults.md list this table.
"""

from __future__ import annotations

from harness.faults.base import Fault
from harness.registry import Registry

_BUILTIN_MODULES = ("harness.faults.can", "harness.faults.sensors", "harness.faults.boards",
                    "harness.faults.plant")
_FAULTS: Registry[type[Fault]] = Registry(
    "fault", "robodoc_emu.faults", _BUILTIN_MODULES,
    lambda name, _known: f"unknown fault {name!r} (see robodoc-emu faults)")
REGISTRY = _FAULTS.table
register = _FAULTS.register   # class decorator: make a fault type known by its `name`


def all_faults() -> dict[str, type[Fault]]:
    """The catalog, sorted by name."""
    return _FAULTS.all()


def get(name: str) -> type[Fault]:
    """The fault type called `name` (UsageError if there is none)."""
    return _FAULTS.get(name)
