"""Probes streamed to disk: the same series and the same timeseries.csv bytes as in memory,
with bounded memory (samples before each flush leave the lists)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from emulator.probes import ProbeRecorder
from harness.timeseries import write_timeseries


def _fill(rec: ProbeRecorder, rng: np.random.Generator, t0: int, t1: int) -> None:
    """Samples of three series at shared and own instants (ties across series included)."""
    for t in range(t0, t1, 250):
        for name in ("b.x", "a.y", "c.z"):
            if rng.random() < 0.7:
                rec.record(name, t, float(rng.normal()))
        if rng.random() < 0.2:  # a second sample at the same instant
            rec.record("a.y", t, float(rng.normal()))


def test_spooled_series_and_csv_match_in_memory(tmp_path):
    mem, disk = ProbeRecorder(), ProbeRecorder()
    disk.spool_to(tmp_path / "spool")
    ra, rb = np.random.default_rng(7), np.random.default_rng(7)
    for step in range(10):
        lo, hi = step * 10_000, (step + 1) * 10_000
        _fill(mem, ra, lo, hi)
        _fill(disk, rb, lo, hi)
        disk.flush(hi - 250)  # cut at an instant that still has samples: they stay
        assert all(len(disk.channel(n)[0]) < 60 for n in disk.names)  # memory bounded
    for name in mem.names:
        for a, b in zip(mem.series(name), disk.series(name), strict=True):
            assert np.array_equal(a, b)
    (tmp_path / "m").mkdir()
    (tmp_path / "d").mkdir()
    write_timeseries(SimpleNamespace(probes=mem), tmp_path / "m")
    write_timeseries(SimpleNamespace(probes=disk), tmp_path / "d")
    text = (tmp_path / "m" / "timeseries.csv").read_bytes()
    assert text == (tmp_path / "d" / "timeseries.csv").read_bytes()
    assert text.count(b"\n") > 800


def test_flush_without_spool_keeps_everything():
    rec = ProbeRecorder()
    rec.record("x", 5, 1.0)
    rec.flush(10)
    t, v = rec.series("x")
    assert t.tolist() == [5] and v.tolist() == [1.0]


def _merged_csv(rec: ProbeRecorder) -> bytes:
    """The plain writer: csv rows of one heap merge of every series' (t, name, value)."""
    import csv
    import heapq
    import io

    buf = io.StringIO(newline="")
    w = csv.writer(buf)
    w.writerow(["t_s", "probe", "value"])
    for chunk in rec.chunks():
        streams = [[(t, n, v) for t, v in zip(chunk[n][0].tolist(), chunk[n][1].tolist(),
                                              strict=True)] for n in sorted(chunk)]
        for t, n, v in heapq.merge(*streams):
            w.writerow([f"{t // 1_000_000_000}.{t % 1_000_000_000:09d}", n, repr(v)])
    return buf.getvalue().encode()


def test_csv_rows_are_those_of_a_merge_of_the_series(tmp_path):
    """Ties across series go by name, a series' samples at one instant keep their order,
    whole seconds crossed; spooled chunks and the in-memory tail."""
    rec = ProbeRecorder()
    rec.spool_to(tmp_path / "spool")
    rng = np.random.default_rng(3)
    second = 1_000_000_000  # instants on both sides of whole seconds
    for step in range(4):
        lo = (step + 1) * second - 2_500
        _fill(rec, rng, lo, lo + 5_000)
        for t in range(lo, lo + 5_000, 700):
            rec.record("d.state", t, int(rng.integers(0, 5)))
        if step < 3:
            rec.flush(lo + 5_000)
    write_timeseries(SimpleNamespace(probes=rec), tmp_path)
    text = (tmp_path / "timeseries.csv").read_bytes()
    assert text == _merged_csv(rec) and text.count(b"\n") > 150


def test_csv_fields_needing_quotes_read_back(tmp_path):
    """A probe name holding a comma or a quote is quoted, so a CSV reader gets the rows back
    (hand-joined lines would have split such a name into extra columns)."""
    import csv

    rec = ProbeRecorder()
    rec.record('pc.force,"z"', 1_500_000_000, 2.5)
    rec.record("acc1.ferr", 1_500_000_000, -1.0)
    write_timeseries(SimpleNamespace(probes=rec), tmp_path)
    with (tmp_path / "timeseries.csv").open(newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows == [["t_s", "probe", "value"], ["1.500000000", "acc1.ferr", "-1.0"],
                    ["1.500000000", 'pc.force,"z"', "2.5"]]
