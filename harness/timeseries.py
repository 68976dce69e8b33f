"""Writing the run's probes: one CSV in long form (`t_s,probe,value`), time-ordered.

Long form because probes live on different clocks (each board samples at its own instants);
`pandas.read_csv(...).pivot(columns="probe")` or a filter on `probe` gives one series.
"""

from __future__ import annotations

import csv
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np


def _rows(chunk: dict[str, tuple[Any, Any]]) -> Iterator[tuple[str, str, str]]:
    """The rows of one chunk in time order, ties by probe name, each series in its own order
    (what one merge of the series by (time, name) gives): (time in s, probe, value) as the
    text written."""
    names = sorted(chunk)
    times = [np.asarray(chunk[n][0], dtype=np.int64) for n in names]
    if not times or not sum(len(t) for t in times):
        return
    t = np.concatenate(times)
    key = np.concatenate([np.full(len(ti), i) for i, ti in enumerate(times)])
    values: list[str] = []
    for n in names:  # each series' own dtype: an int sample prints as an int
        values.extend(map(repr, np.asarray(chunk[n][1]).tolist()))
    order = np.lexsort((key, t)).tolist()  # stable: equal (time, name) keep their order
    sec, frac = np.divmod(t, 1_000_000_000)
    sec_l, frac_l, key_l = sec.tolist(), frac.tolist(), key.tolist()
    for j in order:
        yield f"{sec_l[j]}.{frac_l[j]:09d}", names[key_l[j]], values[j]


def write_timeseries(system: Any, out_dir: Path, name: str = "timeseries.csv") -> str:
    """Write every probe of `system.probes`; returns the file name.

    Chunk by chunk (`ProbeRecorder.chunks`: every sample of a chunk precedes the next chunk),
    so a long run spooled to disk is written with bounded memory, in the same order as one
    merge of everything.  A chunk is ordered with one numpy sort instead of a merge of
    per-row tuples (a full procedure writes about a million rows).  `csv.writer` with its
    default dialect: CRLF line ends, a field quoted only when it holds a comma, a quote or a
    line end (no probe name or value does today, so the bytes are those of plain joined
    lines)."""
    with open(out_dir / name, "w", newline="") as fh:
        out = csv.writer(fh)
        out.writerow(("t_s", "probe", "value"))
        for chunk in system.probes.chunks():
            out.writerows(_rows(chunk))
    return name
