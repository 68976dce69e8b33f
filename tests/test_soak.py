"""`robodoc-emu soak`: the looping scenario with memory samples, streamed results."""

from __future__ import annotations

import csv
import json

import pytest

from harness.cli import main
from harness.soak import Sample, slope_per_hour


def test_slope_is_least_squares_after_warm_up():
    """Independent: a line of 3 MB per hour after a warm-up jump in the first tenth."""
    samples = [Sample(t * 360.0, 0.0, (500.0 if t == 0 else 100.0 + 0.3 * t), 0, 0.0, 0)
               for t in range(11)]
    assert slope_per_hour(samples, "rss_mb") == pytest.approx(3.0)


@pytest.mark.slow
def test_soak_writes_samples_and_streams(tmp_path, capsys):
    """A short soak: a sample per interval in soak.csv, the summary, the trace, the time
    series written from the spool, and the spool removed."""
    out = tmp_path / "soak"
    rc = main(["soak", "--sim-hours", "0.003", "--every-s", "2", "--out", str(out)])
    assert rc == 0
    rows = list(csv.DictReader((out / "soak.csv").open()))
    assert len(rows) >= 5
    assert [float(r["sim_s"]) for r in rows] == sorted(float(r["sim_s"]) for r in rows)
    assert all(float(r["rss_mb"]) > 10 and int(r["heap_blocks"]) > 1000 for r in rows)
    summary = json.loads((out / "soak.json").read_text())
    assert summary["sim_s"] >= 0.003 * 3600
    assert summary["frames"] == sum(1 for _ in (out / "trace.log").open())
    probes = {line.split(",")[1] for line in (out / "timeseries.csv").open()}
    assert "truth.tip_x_m" in probes
    assert not (out / ".probes").exists()
    assert "RSS  MB: start" in capsys.readouterr().out


@pytest.mark.parametrize("argv,needle", [
    (["--sim-hours", "0"], "--sim-hours"), (["--sim-hours", "nan"], "--sim-hours"),
    (["--every-s", "-1"], "--every-s"), (["--seed", "-2"], "--seed"),
])
def test_soak_bad_input(capsys, argv, needle):
    assert main(["soak", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0]
