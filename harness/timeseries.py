"""Writing the run's probes: one CSV in long form (`t_s,probe,value`), time-ordered.

Long form because probes live on different clocks (each board samples at its own instants);
`pandas.read_csv(...).pivot(columns="probe")` or a filter on `probe` gives one series.
"""

from __future__ import annotations

import csv
import heapq
from collections.abc import Iterator
from pathlib import Path
from typing import Any


def _t(t_ns: int) -> str:
    return f"{t_ns // 1_000_000_000}.{t_ns % 1_000_000_000:09d}"


def _rows(name: str, t: Any, v: Any) -> Iterator[tuple[int, str, float]]:
    for ti, vi in zip(t.tolist(), v.tolist(), strict=True):
        yield ti, name, vi


def write_timeseries(system: Any, out_dir: Path, name: str = "timeseries.csv") -> str:
    """Write every probe of `system.probes`; returns the file name.

    Chunk by chunk (`ProbeRecorder.chunks`: every sample of a chunk precedes the next chunk),
    so a long run spooled to disk is written with bounded memory, in the same order as one
    merge of everything."""
    with open(out_dir / name, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t_s", "probe", "value"])
        for chunk in system.probes.chunks():
            streams = [_rows(pname, *chunk[pname]) for pname in sorted(chunk)]
            for t_ns, pname, value in heapq.merge(*streams):
                w.writerow([_t(t_ns), pname, repr(value)])
    return name
