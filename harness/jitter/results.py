"""Per-point results of a jitter study: each run's metrics (from the plant's truth, computed
by the scenario) and its trace's SYNC-to-set-point latency, aggregated over the point's seeds.

Written as results.csv (one row per point) and results.json (the points with every run).
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from firmware import canmatrix as cm
from harness.jitter.study import Point, Study
from harness.trace import compute_stats, read_trace

# The PC's set-point RPDOs to the three ACCs: the frames the RT loop owes every cycle.
SETPOINT_IDS = tuple(cm.RPDO_BASE[0] + n for n in (cm.NODE_ACC1, cm.NODE_ACC2, cm.NODE_ACC3))
SEED_METRICS = ("force_osc_rms_n", "force_osc_peak_n", "force_settle_s", "force_error_n",
                "track_rms_mm", "track_max_mm")
REACTIONS = ("pause_latency_ms", "stop_latency_ms")
PERCENTILES = (50, 99, 100)


@dataclass(frozen=True)
class PointResult:
    """Aggregates of one point; `sync_pdo_ms` and the reaction latencies pooled over seeds."""

    point: Point
    runs: tuple[dict[str, Any], ...]  # result lines, in seed order
    sync_pdo_ms: np.ndarray

    def metric(self, name: str) -> np.ndarray:
        """One value per run (NaN where the run has none)."""
        return np.array([_num(r["metrics"].get(name)) for r in self.runs], dtype=float)

    @property
    def hazard(self) -> bool:
        return any(r["outcome"] == "hazard" for r in self.runs)

    def row(self, study: Study) -> dict[str, Any]:
        out: dict[str, Any] = {"point": self.point.index}
        for s, v in zip(study.sweeps, self.point.values, strict=True):
            out[s.key] = v
        out["seeds"] = len(self.runs)
        for name in SEED_METRICS:
            a = self.metric(name)
            out[f"{name}_mean"] = _r(np.nanmean(a)) if np.isfinite(a).any() else None
            out[f"{name}_min"] = _r(np.nanmin(a)) if np.isfinite(a).any() else None
            out[f"{name}_max"] = _r(np.nanmax(a)) if np.isfinite(a).any() else None
        for name in REACTIONS:
            a = self.metric(name)
            a = a[np.isfinite(a)]
            short = name.removesuffix("_latency_ms")
            for p in PERCENTILES:
                out[f"{short}_{_pname(p)}_ms"] = _r(np.percentile(a, p)) if a.size else None
        for p in PERCENTILES:
            out[f"sync_pdo_latency_{_pname(p)}_ms"] = (
                _r(np.percentile(self.sync_pdo_ms, p)) if self.sync_pdo_ms.size else None)
        out["rt_overruns"] = int(np.nansum(self.metric("rt_overruns")))
        out["hazard"] = self.hazard
        out["outcomes"] = " ".join(sorted({r["outcome"] for r in self.runs}))
        out["run_ids"] = " ".join(r["run_id"] for r in self.runs)
        return out


def _pname(p: int) -> str:
    return "max" if p == 100 else f"p{p}"


def _num(v: Any) -> float:
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else math.nan


def _r(x: float) -> float:
    return round(float(x), 6)


def sync_pdo_latency_ms(trace: Path) -> np.ndarray:
    """Latency from the end of each SYNC to the end of each set-point RPDO after it (ms), by
    the trace statistics of `robodoc-emu trace --stats`."""
    if not trace.exists():
        return np.zeros(0)
    st = compute_stats(read_trace(trace))
    lat = [ns for (ext, cid), ids in st.ids.items() if not ext and cid in SETPOINT_IDS
           for ns in ids.after_sync_ns]
    return np.asarray(lat, dtype=float) / 1e6


def collect(study: Study, lines: list[dict[str, Any]], out_dir: Path) -> list[PointResult]:
    """Each point's result lines and trace latencies (a run missing from `lines` is left out
    of its point)."""
    by_id = {ln["run_id"]: ln for ln in lines}
    results = []
    for point in study.points:
        runs = tuple(by_id[r.run_id] for r in point.runs if r.run_id in by_id)
        lat = [sync_pdo_latency_ms(out_dir / "golden" / r["run_id"] / "trace.log") for r in runs]
        results.append(PointResult(point, runs, np.concatenate(lat) if lat else np.zeros(0)))
    return results


def onset(study: Study, results: list[PointResult]) -> list[dict[str, Any]]:
    """Per value of the second sweep (or once): the first point along the first sweep whose
    seed-mean force oscillation RMS exceeds `study.unstable_rms_n` (None: none does)."""
    if study.unstable_rms_n is None:
        return []
    groups: dict[Any, list[PointResult]] = {}
    for r in results:
        groups.setdefault(r.point.values[1:], []).append(r)
    out = []
    for rest, group in groups.items():
        first = None
        for r in group:  # in the order of the first sweep's values
            a = r.metric("force_osc_rms_n")
            if np.isfinite(a).any() and np.nanmean(a) > study.unstable_rms_n:
                first = r.point.values[0]
                break
        out.append({"at": dict(zip([s.key for s in study.sweeps[1:]], rest, strict=True)),
                    study.sweeps[0].key: first, "unstable_rms_n": study.unstable_rms_n})
    return out


def write(study: Study, results: list[PointResult], out_dir: Path) -> dict[str, Path]:
    """results.csv and results.json in out_dir."""
    rows = [r.row(study) for r in results]
    csv_path = out_dir / "results.csv"
    with csv_path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]) if rows else ["point"])
        w.writeheader()
        w.writerows(rows)
    doc = {
        "study": study.name, "scenario": study.scenario, "seeds": list(study.seeds),
        "sweeps": [{"key": s.key, "values": list(s.values), "label": s.label, "unit": s.unit,
                    "scale": s.scale} for s in study.sweeps],
        "unstable_rms_n": study.unstable_rms_n, "onset": onset(study, results),
        "points": [{**row, "runs": [{k: r[k] for k in ("run_id", "seed", "outcome", "reason",
                                                       "trace_sha256", "overrides", "metrics")}
                                    for r in res.runs]}
                   for row, res in zip(rows, results, strict=True)],
    }
    json_path = out_dir / "results.json"
    json_path.write_text(json.dumps(doc, indent=2, default=str) + "\n")
    return {"csv": csv_path, "json": json_path}
