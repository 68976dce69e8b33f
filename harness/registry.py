"""One loader for the registries of classes found by name (scenarios, faults).

A `Registry` is a table name -> class.  Its built-in classes register themselves (with the
`register` decorator) when their modules are imported; third-party ones arrive through an
entry-point group, each entry point naming a class, as python-can finds its interfaces.  Both
are loaded on first use, once.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from importlib.metadata import entry_points
from typing import Generic, TypeVar

from harness.errors import UsageError

T = TypeVar("T", bound=type)


class Registry(Generic[T]):
    """Classes of one kind by their `name`: `builtin_modules` and the entry points of `group`.

    `unknown(name, known_names)` words the UsageError for a name that is not there.
    """

    def __init__(self, kind: str, group: str, builtin_modules: tuple[str, ...],
                 unknown: Callable[[str, list[str]], str]) -> None:
        self.kind = kind
        self.group = group
        self.builtin_modules = builtin_modules
        self.table: dict[str, T] = {}
        self._unknown = unknown
        self._loaded = False

    def register(self, cls: T) -> T:
        """Class decorator: make `cls` known by its `name` (the same name twice is an error)."""
        name = getattr(cls, "name", "")
        if not name:
            raise ValueError(f"{cls.__name__} has no name")
        if name in self.table and self.table[name] is not cls:
            raise ValueError(f"{self.kind} {name!r} registered twice")
        self.table[name] = cls
        return cls

    def _load(self) -> None:
        if self._loaded:
            return
        self._loaded = True
        for mod in self.builtin_modules:
            importlib.import_module(mod)
        for ep in entry_points(group=self.group):
            self.register(ep.load())

    def all(self) -> dict[str, T]:
        """Every class, sorted by name."""
        self._load()
        return dict(sorted(self.table.items()))

    def get(self, name: str) -> T:
        """The class called `name`; a UsageError for an unknown one."""
        self._load()
        try:
            return self.table[name]
        except KeyError:
            raise UsageError(self._unknown(name, sorted(self.table))) from None
