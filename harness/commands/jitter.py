"""Run a timing-jitter study from a TOML file (docs/jitter.md).

Sweeps one or two timing parameters (any configuration key: pc.rt.latency_width_ns,
pc.rt.compute_std_ns, traffic.period_ns ...) over a scenario, several seeds per point, in
parallel through the campaign runner (local processes or Dask).  Per point: force oscillation
in contact (RMS, peak, from the plant's true force), tracking error (true tip against the
commanded line), pause and stop reaction latency (p50, p99, max), SYNC-to-set-point latency
from the trace, and whether any run was a hazard.  OUT holds results.csv, results.json,
metrics.png, latency.png, and every run's trace and summary under golden/RUN_ID/.

examples:
  robodoc-emu jitter examples/jitter/rt-jitter.toml --workers 2
  robodoc-emu jitter study.toml --out out/s --scheduler tcp://host:8786
  robodoc-emu jitter study.toml --out out/s --resume       finish an interrupted study

A run is replayed with `robodoc-emu run SCENARIO --seed N --set KEY=VALUE...` (its seed and
overrides are in results.json); its trace is byte-identical.
"""

from __future__ import annotations

import argparse
from pathlib import Path

HELP = "sweep timing parameters over a scenario (seeds per point); results, figures"


def add_arguments(p: argparse.ArgumentParser) -> None:
    from harness.campaign.options import add_runner_arguments

    add_runner_arguments(p, "study", "jitter/<study name>")


def main(args: argparse.Namespace) -> int:
    from harness.campaign.options import check_runner_arguments
    from harness.campaign.results import RESULTS, read_results
    from harness.campaign.runner import run_campaign
    from harness.jitter import figures, results
    from harness.jitter.study import load

    check_runner_arguments(args)
    study = load(args.file)
    out = args.out or Path("jitter") / study.name
    run = run_campaign(study.campaign(), out, workers=args.workers, scheduler=args.scheduler,
                       resume=args.resume, progress=not args.no_progress)
    lines, _ = read_results(out / RESULTS)
    points = results.collect(study, lines, out)
    files = results.write(study, points, out)
    files.update(figures.write(study, points, out))
    for r in points:
        row = r.row(study)
        shown = ", ".join(f"{s.label} {s.shown(v):g} {s.unit}".rstrip()
                          for s, v in zip(study.sweeps, r.point.values, strict=True))
        print(f"{shown}: force osc RMS {row['force_osc_rms_n_mean']} N (max "
              f"{row['force_osc_rms_n_max']}), peak {row['force_osc_peak_n_max']} N, "
              f"pause p50 {row['pause_p50_ms']} ms, SYNC->set-point p99 "
              f"{row['sync_pdo_latency_p99_ms']} ms, {row['outcomes']}"
              f"{'  HAZARD' if row['hazard'] else ''}")
    for o in results.onset(study, points):
        s0 = study.sweeps[0]
        v = o[s0.key]
        where = ", ".join(f"{k}={x}" for k, x in o["at"].items())
        print(f"loses stability (force oscillation RMS > {o['unstable_rms_n']:g} N) "
              + (f"at {s0.label} {s0.shown(v):g} {s0.unit}" if v is not None
                 else "nowhere on the grid") + (f" ({where})" if where else ""))
    print(f"{study.name}: {run.planned} runs ({run.skipped} already done) in {run.wall_s:.1f} s "
          f"on {run.workers} workers; results in {', '.join(str(p) for p in files.values())}")
    return 1 if any(ln["outcome"] == "harness_error" for ln in lines) else 0
