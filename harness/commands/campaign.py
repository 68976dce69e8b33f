"""Run a fault-injection campaign from a TOML file (docs/campaigns.md).

The plan is scenarios x faults x parameter grids or random samples x trigger instants x seeds,
after one golden (fault-free) run per scenario and seed.  Results are appended run by run to
OUT/results.jsonl; an interrupted campaign loses nothing and --resume finishes it.  At the
end OUT holds summary.csv, summary.png and summary.txt (outcome counts by fault type,
detection latency percentiles), printed too.

examples:
  robodoc-emu campaign examples/campaigns/all-faults.toml --workers 2
  robodoc-emu campaign c.toml --out out/c --resume           finish an interrupted campaign
  robodoc-emu campaign c.toml --dry-run                      list the plan
  robodoc-emu campaign c.toml --scheduler tcp://host:8786    on a Dask cluster
  robodoc-emu campaign c.toml --out out/c --replay RUN_ID    rerun one run, write its trace

exit status: 0 when every run was classified (whatever the outcomes), 1 if a run ended as a
harness_error or a replay's trace differs from the campaign's, 2 for bad input.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from harness.errors import UsageError

HELP = "run a fault-injection campaign (local processes or a Dask cluster)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    from harness.campaign.options import add_runner_arguments

    add_runner_arguments(p, "campaign", "campaigns/<campaign name>")
    p.add_argument("--limit", type=int, default=None, metavar="N",
                   help="run only the first N runs of the plan")
    p.add_argument("--dry-run", action="store_true", help="list the plan and exit")
    p.add_argument("--replay", default=None, metavar="RUN_ID",
                   help="rerun one run of the plan into OUT/replay/RUN_ID (trace, summary)")


def main(args: argparse.Namespace) -> int:
    from harness.campaign import report
    from harness.campaign.options import check_runner_arguments
    from harness.campaign.plan import load
    from harness.campaign.results import RESULTS, read_results
    from harness.campaign.runner import plan_lines, run_campaign

    check_runner_arguments(args)
    campaign = load(args.file)
    out = args.out or Path("campaigns") / campaign.name
    if args.dry_run:
        for line in plan_lines(campaign, args.limit):
            print(json.dumps(line))
        return 0
    if args.replay:
        return _replay(campaign, out, args.replay)
    run = run_campaign(campaign, out, workers=args.workers, scheduler=args.scheduler,
                       resume=args.resume, limit=args.limit, progress=not args.no_progress)
    lines, _ = read_results(out / RESULTS)
    wanted = {r.run_id for r in campaign.runs[: args.limit]} if args.limit else None
    mine = [ln for ln in lines if wanted is None or ln["run_id"] in wanted]
    files = report.write(out, mine)
    print(report.text(report.summarise(mine)), end="")
    rate = run.ran / run.wall_s * 60 if run.wall_s else float("nan")
    print(f"{campaign.name}: {run.planned} planned, {run.skipped} already done, {run.ran} run "
          f"in {run.wall_s:.1f} s on {run.workers} workers ({rate:.1f} runs/min); "
          f"results in {out / RESULTS}, summary {files['csv'].name} {files['png'].name}")
    return 1 if any(ln["outcome"] == "harness_error" for ln in mine) else 0


def _replay(campaign, out: Path, run_id: str) -> int:
    from harness.campaign.results import RESULTS, read_results
    from harness.campaign.task import _sha
    from harness.run import execute

    planned = {r.run_id: r for r in campaign.runs}
    if run_id not in planned:
        raise UsageError(f"--replay {run_id}: no such run in the plan of {campaign.path} "
                         "(see --dry-run)")
    spec = planned[run_id].spec
    rdir = out / "replay" / run_id
    result = execute(spec, rdir)
    sha = _sha(rdir / "trace.log")
    lines, _ = read_results(out / RESULTS)
    line = next((ln for ln in lines if ln["run_id"] == run_id), None)
    print(f"{run_id}: {result.outcome}; trace {rdir / 'trace.log'} sha256 {sha}")
    if line is None:
        print("  (no result line for it in this --out yet: nothing to compare)")
        return 0
    if line.get("trace_sha256") == sha:
        print("  same trace bytes as the campaign's run")
        return 0
    print(f"  trace differs from the campaign's run (sha256 {line.get('trace_sha256')})",
          file=sys.stderr)
    return 1
