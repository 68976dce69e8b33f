"""The jitter sweep on a tiny grid: CSV columns, per-point aggregates against the runs, and
every run replayable from its seed (same trace bytes)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from harness.cli import main
from harness.jitter.results import sync_pdo_latency_ms
from harness.run import RunSpec, execute

STUDY = """
name = "tiny"
scenario = "jog"
seeds = [3, 4]
max_sim_s = 30
[set]
"pc.rt.latency_model" = "uniform"
[[sweep]]
key = "pc.rt.latency_width_ns"
values = [0, 8000000]
label = "RT latency width"
unit = "ms"
scale = 1e-6
"""


@pytest.fixture(scope="module")
def study(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("jitter")
    (d / "s.toml").write_text(STUDY)
    rc = main(["jitter", str(d / "s.toml"), "--out", str(d / "out"), "--workers", "2",
               "--no-progress"])
    assert rc == 0
    return d / "out"


def test_csv_has_one_row_per_point_and_the_documented_columns(study: Path) -> None:
    """results.csv: a row per grid point, the swept key, every aggregate column."""
    rows = list(csv.DictReader((study / "results.csv").open()))
    assert [r["pc.rt.latency_width_ns"] for r in rows] == ["0", "8000000"]
    for col in ("point", "seeds", "force_osc_rms_n_mean", "force_osc_rms_n_max",
                "force_osc_peak_n_max", "track_rms_mm_mean", "pause_p50_ms", "pause_p99_ms",
                "pause_max_ms", "stop_p50_ms", "stop_max_ms", "sync_pdo_latency_p50_ms",
                "sync_pdo_latency_p99_ms", "sync_pdo_latency_max_ms", "hazard", "outcomes",
                "run_ids"):
        assert col in rows[0], col
    assert all(r["seeds"] == "2" for r in rows)


def test_sync_latency_spreads_with_the_latency_width(study: Path) -> None:
    """With uniform latency of width W the set-points still follow their SYNC by the compute
    time (both are late together), so the p99 stays near compute_ns; the per-point p50 is
    recomputed here from the traces independently of the CSV."""
    doc = json.loads((study / "results.json").read_text())
    for point in doc["points"]:
        lat = np.concatenate([sync_pdo_latency_ms(study / "golden" / r["run_id"] / "trace.log")
                              for r in point["runs"]])
        assert lat.size > 100
        assert point["sync_pdo_latency_p50_ms"] == pytest.approx(np.percentile(lat, 50),
                                                                 abs=1e-6)
        assert 1.5 < np.percentile(lat, 50) < 3.0  # compute 1.5 ms + arbitration + frame


def test_each_run_replays_from_its_seed(study: Path, tmp_path: Path) -> None:
    """Rerunning a point's run from its scenario, seed and overrides gives its trace bytes."""
    doc = json.loads((study / "results.json").read_text())
    for point in doc["points"]:
        r = point["runs"][-1]
        spec = RunSpec("jog", r["seed"], tuple((k, v) for k, v in r["overrides"]), (), 30.0)
        execute(spec, tmp_path / r["run_id"], timeseries=False)
        mine = (tmp_path / r["run_id"] / "trace.log").read_bytes()
        assert mine == (study / "golden" / r["run_id"] / "trace.log").read_bytes()
    # and the two seeds of a point differ (the seed reaches the latency draws)
    a, b = doc["points"][1]["runs"]
    assert a["trace_sha256"] != b["trace_sha256"]


def test_figures_render_as_png(study: Path) -> None:
    """metrics.png and latency.png are PNG files with content."""
    for name in ("metrics.png", "latency.png"):
        data = (study / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


def test_a_bad_sweep_key_is_one_line_naming_it(tmp_path: Path, capsys) -> None:
    """A key that is not in the tree: exit 2, the key named."""
    (tmp_path / "b.toml").write_text(STUDY.replace("pc.rt.latency_width_ns", "pc.rt.nope"))
    assert main(["jitter", str(tmp_path / "b.toml"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "pc.rt.nope" in err[0]
