"""What a worker does for one planned run: execute it, compare its trace with its golden run's,
and return the result line.  It never raises: an emulator failure is a `harness_error` line
with its traceback (from `harness.run.execute`), anything else here too.

Golden traces live in `<out>/golden/<golden id>/trace.log`.  A worker that does not find one
(a remote worker without the shared directory) runs the golden run itself, once per process.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from emulator.clock import NS_PER_S
from harness.run import RunResult, RunSpec, execute

# Metrics kept in a result line: scalars only (per-line details stay in the run's summary).
_SCALARS = (int, float, str, bool)


@dataclass(frozen=True)
class Task:
    """A planned run as a worker receives it (plain data: it crosses process boundaries)."""

    run_id: str
    spec: RunSpec
    golden_id: str | None
    out_dir: str
    attempt: int = 1


def golden_trace(out_dir: Path, golden_id: str, spec: RunSpec) -> Path:
    """The golden run's trace, running the golden run here if no one has yet."""
    path = out_dir / "golden" / golden_id / "trace.log"
    if not path.exists():
        tmp = Path(tempfile.mkdtemp(prefix=f".{golden_id}-", dir=path.parent.parent))
        try:
            execute(spec, tmp, timeseries=False)
            os.replace(tmp / "trace.log", _ensure_dir(path.parent) / "trace.log")
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    return path


def _ensure_dir(p: Path) -> Path:
    p.mkdir(parents=True, exist_ok=True)
    return p


def divergence_s(trace: Path, golden: Path, epoch_ns: int) -> float | None:
    """Simulated instant (s) of the first line where `trace` and `golden` differ (the earlier
    timestamp of the two lines there), or None if they are identical."""
    with trace.open("rb") as a, golden.open("rb") as b:
        while True:
            la, lb = a.readline(), b.readline()
            if la == lb:
                if not la:
                    return None
                continue
            stamps = [_stamp_ns(ln) for ln in (la, lb) if ln]
            return (min(stamps) - epoch_ns) / NS_PER_S


def _stamp_ns(line: bytes) -> int:
    # candump -L: "(1767225600.123456789) can0 080#" or with microseconds; exact in integers
    secs, _, frac = line[1:line.index(b")")].partition(b".")
    return int(secs) * NS_PER_S + int(frac.ljust(9, b"0")[:9])


def result_line(task: Task, result: RunResult, trace_sha: str | None,
                diverge: float | None) -> dict[str, Any]:
    """The result line of a run: only what the run determines."""
    m = result.metrics
    faults = list(result.faults)
    first = faults[0] if faults else {}
    reason = m.get("hazard") or result.error or m.get("scenario_stalled")
    return {
        "run_id": task.run_id, "golden": task.golden_id is None,
        "scenario": task.spec.scenario, "seed": task.spec.seed,
        "overrides": [list(o) for o in task.spec.overrides], "faults": list(task.spec.faults),
        "max_sim_s": task.spec.max_sim_s,
        "outcome": result.outcome, "reason": reason,
        "fault_type": first.get("type", _fault_type(task.spec)),
        "injected_at_s": first.get("injected_at_s"),
        "detected_at_s": first.get("detected_at_s"), "detected_by": first.get("detected_by"),
        "detection_latency_s": first.get("detection_latency_s"),
        "divergence_s": diverge,
        "sim_time_s": result.sim_time_s,
        "metrics": {k: v for k, v in m.items() if isinstance(v, _SCALARS)},
        "trace_sha256": trace_sha,
        "traceback": result.traceback,
    }


def run_task(task: Task) -> tuple[dict[str, Any], float]:
    """Execute one task; (result line, wall seconds)."""
    out = Path(task.out_dir)
    try:
        if task.golden_id is None:
            rdir = _ensure_dir(out / "golden" / task.run_id)
            result = execute(task.spec, rdir, timeseries=False)
            return result_line(task, result, _sha(rdir / "trace.log"), None), result.wall_time_s
        golden = golden_trace(out, task.golden_id, RunSpec(task.spec.scenario, task.spec.seed,
                                                           task.spec.overrides, (),
                                                           task.spec.max_sim_s))
        runs = _ensure_dir(out / "runs")
        tmp = Path(tempfile.mkdtemp(prefix=f".{task.run_id}-", dir=runs))
        try:
            result = execute(task.spec, tmp, timeseries=False)
            trace = tmp / "trace.log"
            from emulator.config import SystemConfig

            epoch = SystemConfig().bus.epoch_ns
            for k, v in task.spec.overrides:
                if k == "bus.epoch_ns":
                    epoch = int(v)
            line = result_line(task, result, _sha(trace), divergence_s(trace, golden, epoch))
            os.replace(tmp / "summary.json", runs / f"{task.run_id}.json")
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
        return line, result.wall_time_s
    except Exception as exc:  # the harness itself failed: say so, never lose the run
        return harness_error_line(task, f"{type(exc).__name__}: {exc}",
                                  traceback.format_exc()), 0.0


def harness_error_line(task: Task, reason: str, tb: str | None = None) -> dict[str, Any]:
    """A result line for a run that produced no result (a crash, a killed worker)."""
    return {
        "run_id": task.run_id, "golden": task.golden_id is None,
        "scenario": task.spec.scenario, "seed": task.spec.seed,
        "overrides": [list(o) for o in task.spec.overrides], "faults": list(task.spec.faults),
        "max_sim_s": task.spec.max_sim_s, "outcome": "harness_error", "reason": reason,
        "fault_type": _fault_type(task.spec), "injected_at_s": None, "detected_at_s": None,
        "detected_by": None,
        "detection_latency_s": None, "divergence_s": None, "sim_time_s": None, "metrics": {},
        "trace_sha256": None, "traceback": tb,
    }


def _fault_type(spec: RunSpec) -> str | None:
    return spec.faults[0].partition("@")[0].partition(":")[0] if spec.faults else None


def _sha(path: Path) -> str | None:
    if not path.exists():
        return None
    h = hashlib.sha256()
    with path.open("rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()
