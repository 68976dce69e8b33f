"""Soak test: the `loop` scenario (the move procedure's moves, repeated) for --sim-hours of
simulated time, with the process's memory sampled every --every-s simulated seconds.

Writes soak.csv (one row per sample: simulated and wall seconds, RSS in MB, the Python heap as
live memory blocks and, with --tracemalloc, in MB, frames so far; appended as it goes),
soak.json (start, middle, end and the slopes per simulated hour), trace.log and
timeseries.csv (both streamed to disk during the run).
Memory should stay flat: a slope near zero.

examples:
  robodoc-emu soak --sim-hours 1                       one simulated hour, results in runs/soak
  robodoc-emu soak --sim-hours 0.1 --every-s 30 --out out/soak
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from harness.config import parse_set
from harness.errors import UsageError

HELP = "run the looping scenario for hours of simulated time and report memory (RSS, heap)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--sim-hours", type=float, default=1.0,
                   help="simulated duration in hours (default 1)")
    p.add_argument("--every-s", type=float, default=60.0,
                   help="simulated seconds between memory samples (default 60)")
    p.add_argument("--seed", type=int, default=0, help="run seed (default 0)")
    p.add_argument("--out", type=Path, default=Path("runs") / "soak",
                   help="output directory (default runs/soak)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a configuration value (repeatable), as for run")
    p.add_argument("--tracemalloc", action="store_true",
                   help="also measure the Python heap in bytes with tracemalloc (exact, but "
                        "about ten times slower); without it the heap is the interpreter's "
                        "count of live memory blocks")


def main(args: argparse.Namespace) -> int:
    for name in ("sim_hours", "every_s"):
        value = getattr(args, name)
        if not (math.isfinite(value) and value > 0):
            raise UsageError(f"--{name.replace('_', '-')} must be a positive number, got {value}")
    if args.seed < 0:
        raise UsageError(f"--seed must be a non-negative integer, got {args.seed}")
    from harness.soak import run_soak

    r = run_soak(args.sim_hours, args.out, seed=args.seed, every_s=args.every_s,
                 overrides=parse_set(args.set), heap=args.tracemalloc)
    s, m, e = r["start"], r["middle"], r["end"]
    print(f"soak {r['sim_s']:.0f} s simulated in {r['wall_s']:.0f} s "
          f"({r['real_time_factor']:.2f}x real time), {r['loops']} loops, {r['frames']} frames")
    print(f"  RSS  MB: start {s['rss_mb']:.1f}  middle {m['rss_mb']:.1f}  end {e['rss_mb']:.1f}"
          f"  slope {r['rss_slope_mb_per_sim_hour']:+.2f} MB/sim-hour")
    print(f"  heap blocks: start {s['heap_blocks']}  middle {m['heap_blocks']}  "
          f"end {e['heap_blocks']}  slope {r['heap_blocks_slope_per_sim_hour']:+.0f} "
          "per sim-hour")
    if r["heap_slope_mb_per_sim_hour"] is not None:
        print(f"  heap MB: start {s['heap_mb']:.1f}  middle {m['heap_mb']:.1f}  "
              f"end {e['heap_mb']:.1f}  slope {r['heap_slope_mb_per_sim_hour']:+.2f} "
              "MB/sim-hour")
    print(f"  results in {args.out}/ (soak.csv, soak.json, trace.log, timeseries.csv)")
    return 0
