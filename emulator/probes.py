"""One probe mechanism for time series and one event log, written at the end of a run."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass(frozen=True)
class Event:
    """Something that happened: when (simulation ns), which node, what, and details."""

    t_ns: int
    source: str
    kind: str
    details: dict[str, Any] = field(default_factory=dict)

    def as_json(self) -> dict[str, Any]:
        return {"t": self.t_ns / 1e9, "source": self.source, "kind": self.kind, **self.details}


class EventLog:
    """Append-only list of events, in time order."""

    def __init__(self) -> None:
        self.events: list[Event] = []
        self.subscribers: list[Callable[[Event], None]] = []

    def add(self, t_ns: int, source: str, kind: str, details: dict[str, Any]) -> None:
        ev = Event(t_ns, source, kind, dict(details))
        self.events.append(ev)
        for cb in self.subscribers:
            cb(ev)


class ProbeRecorder:
    """Named time series: each `record(name, t_ns, value)` appends one sample."""

    def __init__(self) -> None:
        self._t: dict[str, list[int]] = {}
        self._v: dict[str, list[float]] = {}

    def record(self, name: str, t_ns: int, value: float) -> None:
        t = self._t.get(name)
        if t is None:
            t = self._t[name] = []
            self._v[name] = []
        t.append(t_ns)
        self._v[name].append(float(value))

    def channel(self, name: str) -> tuple[list[int], list[float]]:
        """The (times, values) lists of one series, created if new: a high-rate recorder
        appends to them directly (values as float, as `record` stores them)."""
        t = self._t.get(name)
        if t is None:
            t = self._t[name] = []
            self._v[name] = []
        return t, self._v[name]

    @property
    def names(self) -> list[str]:
        return sorted(self._t)

    def series(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(t_ns int64 array, values float64 array) of one probe."""
        return np.asarray(self._t[name], dtype=np.int64), np.asarray(self._v[name])
