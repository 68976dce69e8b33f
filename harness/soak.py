"""Soak: the `loop` scenario for hours of simulated time, memory sampled at intervals.

Every `every_s` of simulated time the monitor flushes the probes to disk (the trace writers
stream already), collects garbage, then samples the process's resident set (RSS, from /proc)
and the Python heap: the interpreter's live memory blocks (`sys.getallocatedblocks`, free to
read) and, with `heap=True`, tracemalloc's bytes still allocated by Python (exact, but
tracemalloc slows the emulator about tenfold or more); and appends one row to `soak.csv` at
once, so a run that dies keeps what it measured.  The summary gives RSS and heap at the
start, middle and end and their least-squares slope in MB per simulated hour after the first
tenth of the run (imports, caches and the first loop warm up there).
"""

from __future__ import annotations

import csv
import gc
import json
import os
import shutil
import sys
import time
import tracemalloc
from collections.abc import Generator
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import simpy
from tqdm import tqdm

from emulator.clock import NS_PER_S, ns
from emulator.config import SystemConfig
from emulator.system import build_system
from harness.config import apply_overrides
from harness.run import PROBE_SPOOL, stream_probes
from harness.scenarios.base import Operator
from harness.scenarios.loop import LoopParams, LoopScenario
from harness.timeseries import write_timeseries
from harness.tracewriter import TraceWriter

MB = 1 << 20


@dataclass(frozen=True)
class Sample:
    """One measurement: simulated and wall time, memory in MB."""

    sim_s: float
    wall_s: float
    rss_mb: float
    heap_blocks: int
    heap_mb: float  # NaN without tracemalloc
    frames: int


def rss_bytes() -> int:
    """Resident set size of this process now (Linux /proc; 0 where unavailable)."""
    try:
        with open("/proc/self/statm") as fh:
            return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return 0


def slope_per_hour(samples: list[Sample], field: str) -> float:
    """Least-squares slope of `field` per simulated hour after the first tenth of the run."""
    rest = samples[len(samples) // 10:]
    if len(rest) < 2:
        return float("nan")
    x = np.array([s.sim_s / 3600.0 for s in rest])
    y = np.array([getattr(s, field) for s in rest])
    return float(np.polyfit(x, y, 1)[0])


def run_soak(sim_hours: float, out_dir: Path, seed: int = 0, every_s: float = 60.0,
             overrides: dict[str, Any] | None = None, heap: bool = False,
             progress: bool = True) -> dict[str, Any]:
    """Run the soak; write trace.log, timeseries.csv, soak.csv, soak.json in `out_dir`."""
    if heap:
        tracemalloc.start()
    cfg = apply_overrides(SystemConfig(), overrides or {})
    out_dir.mkdir(parents=True, exist_ok=True)
    duration_s = sim_hours * 3600.0
    scenario = LoopScenario(LoopParams(duration_s=duration_s))
    system = build_system(cfg, seed)
    stream_probes(system, out_dir / PROBE_SPOOL)
    writer = TraceWriter(out_dir / "trace.log")
    frames = [0]

    def count(msg: Any) -> None:
        frames[0] += 1

    system.bus.add_listener(writer)
    system.bus.add_listener(count)
    env = system.env
    samples: list[Sample] = []
    wall0 = time.perf_counter()
    bar = tqdm(total=round(duration_s), unit="sim s", disable=not progress, leave=False)
    log = open(out_dir / "soak.csv", "w", newline="")
    rows = csv.writer(log)
    rows.writerow(["sim_s", "wall_s", "rss_mb", "heap_blocks", "heap_mb", "frames"])

    def sample() -> None:
        system.probes.flush(env._now)
        gc.collect()
        s = Sample(env._now / NS_PER_S, time.perf_counter() - wall0, rss_bytes() / MB,
                   sys.getallocatedblocks(),
                   tracemalloc.get_traced_memory()[0] / MB if heap else float("nan"), frames[0])
        samples.append(s)
        rows.writerow([f"{s.sim_s:.1f}", f"{s.wall_s:.1f}", f"{s.rss_mb:.2f}", s.heap_blocks,
                       f"{s.heap_mb:.2f}", s.frames])
        log.flush()
        bar.update(round(s.sim_s) - bar.n)

    def monitor() -> Generator[simpy.Event, None, None]:
        while True:
            sample()
            yield env.timeout(ns(every_s))

    env.process(monitor())
    proc = env.process(scenario.script(Operator(system)))
    try:
        env.run(until=proc | env.timeout(ns(duration_s + 120.0)))
        sample()
    finally:
        writer.close()
        bar.close()
        log.close()
    write_timeseries(system, out_dir)
    system.probes.close()
    shutil.rmtree(out_dir / PROBE_SPOOL, ignore_errors=True)
    if heap:
        tracemalloc.stop()
    mid = samples[len(samples) // 2]
    result = {
        "sim_hours": sim_hours, "seed": seed, "every_s": every_s, "loops": scenario.loops,
        "sim_s": samples[-1].sim_s, "wall_s": samples[-1].wall_s,
        "real_time_factor": samples[-1].sim_s / samples[-1].wall_s,
        "frames": frames[0],
        "start": asdict(samples[0]), "middle": asdict(mid), "end": asdict(samples[-1]),
        "rss_slope_mb_per_sim_hour": slope_per_hour(samples, "rss_mb"),
        "heap_blocks_slope_per_sim_hour": slope_per_hour(samples, "heap_blocks"),
        "heap_slope_mb_per_sim_hour": slope_per_hour(samples, "heap_mb") if heap else None,
    }
    (out_dir / "soak.json").write_text(json.dumps(result, indent=2) + "\n")
    return result
