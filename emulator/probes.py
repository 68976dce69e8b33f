"""One probe mechanism for time series (in memory, or streamed to disk for long runs) and
one event log."""

from __future__ import annotations

from bisect import bisect_left
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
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
    """Named time series: each `record(name, t_ns, value)` appends one sample.

    Held in memory unless `spool_to(directory)` was called: then each `flush(now_ns)` moves
    every sample taken before `now_ns` to one binary file per series (int64 ns, float64
    value), so a long run's memory stays flat.  Samples are recorded at the current simulated
    instant, so everything flushed precedes everything kept: `chunks()` hands the series over
    flush by flush, each chunk entirely before the next, and `series()` reads a whole one back.
    """

    def __init__(self) -> None:
        self._t: dict[str, list[int]] = {}
        self._v: dict[str, list[float]] = {}
        self._dir: Path | None = None
        self._files: dict[str, tuple[Any, Any]] = {}  # name -> (times file, values file)
        self._flushed: list[dict[str, int]] = []  # per flush: samples moved, per series

    def record(self, name: str, t_ns: int, value: float) -> None:
        t = self._t.get(name)
        if t is None:
            t = self._t[name] = []
            self._v[name] = []
        t.append(t_ns)
        self._v[name].append(float(value))

    def channel(self, name: str) -> tuple[list[int], list[float]]:
        """The (times, values) lists of one series, created if new: a high-rate recorder
        appends to them directly (values as float, as `record` stores them).  A flush empties
        them in place, so the lists stay valid."""
        t = self._t.get(name)
        if t is None:
            t = self._t[name] = []
            self._v[name] = []
        return t, self._v[name]

    @property
    def names(self) -> list[str]:
        return sorted(self._t)

    # -- streaming to disk ---------------------------------------------------------------------
    def spool_to(self, directory: Path) -> None:
        """Keep flushed samples in `directory` (created) instead of memory."""
        directory.mkdir(parents=True, exist_ok=True)
        self._dir = directory

    def flush(self, now_ns: int) -> None:
        """Move every sample taken before `now_ns` to the spool (no-op without one)."""
        if self._dir is None:
            return
        moved: dict[str, int] = {}
        for name, t in self._t.items():
            k = bisect_left(t, now_ns)
            if not k:
                continue
            files = self._files.get(name)
            if files is None:
                base = self._dir / f"{len(self._files):04d}"
                files = self._files[name] = (open(f"{base}.t", "wb"), open(f"{base}.v", "wb"))
            np.asarray(t[:k], dtype=np.int64).tofile(files[0])
            np.asarray(self._v[name][:k], dtype=np.float64).tofile(files[1])
            del t[:k], self._v[name][:k]
            moved[name] = k
        if moved:
            self._flushed.append(moved)

    def close(self) -> None:
        """Close the spool files (the samples stay readable)."""
        for ft, fv in self._files.values():
            ft.close()
            fv.close()

    def _spooled(self, name: str, first: int, count: int) -> tuple[np.ndarray, np.ndarray]:
        ft, fv = self._files[name]
        ft.flush()
        fv.flush()
        return (np.fromfile(ft.name, dtype=np.int64, count=count, offset=8 * first),
                np.fromfile(fv.name, dtype=np.float64, count=count, offset=8 * first))

    def chunks(self) -> Iterator[dict[str, tuple[np.ndarray, np.ndarray]]]:
        """Every series, flush by flush, then what is still in memory; each chunk holds
        `name -> (t_ns, values)` of samples all earlier than the next chunk's."""
        done: dict[str, int] = {}
        for moved in self._flushed:
            chunk = {}
            for name, n in moved.items():
                chunk[name] = self._spooled(name, done.get(name, 0), n)
                done[name] = done.get(name, 0) + n
            yield chunk
        yield {name: (np.asarray(self._t[name], dtype=np.int64), np.asarray(self._v[name]))
               for name in self._t if self._t[name]}

    def series(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(t_ns int64 array, values float64 array) of one probe."""
        tail_t = np.asarray(self._t[name], dtype=np.int64)
        tail_v = np.asarray(self._v[name], dtype=np.float64)
        if name not in self._files:
            return tail_t, tail_v
        n = sum(moved.get(name, 0) for moved in self._flushed)
        t, v = self._spooled(name, 0, n)
        return np.concatenate([t, tail_t]), np.concatenate([v, tail_v])
