"""Performance benchmark; prints JSON on stdout.

Measures, in one process: per scenario (move, mill, full) the whole system's real-time factor
and event rate, bare SimPy on the design's schedule of board instants, and their ratios (under
"scenarios"), the saturated CAN bus in frames per wall second, and the plant alone.  Medians
over --repeat N.
The machine's load changes the absolute numbers; compare ratios measured in one run.
"""

from __future__ import annotations

import argparse
import json

from harness.errors import UsageError

HELP = "performance figures as JSON (real-time factor, events/s, bus frames/s, plant)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--repeat", "--repeats", dest="repeats", type=int, default=3, metavar="N",
                   help="repeats per figure, medians reported (default 3)")
    p.add_argument("--quick", action="store_true",
                   help="one repeat of move (or the --scenario ones) and bare SimPy only "
                        "(no bus, plant or campaign figures)")
    p.add_argument("--scenario", action="append", metavar="NAME",
                   help="benchmark this scenario (repeatable; default move, mill and full)")


def main(args: argparse.Namespace) -> int:
    if args.repeats < 1:
        raise UsageError(f"--repeat/--repeats {args.repeats}: must be at least 1")
    from harness.bench import run_all
    from harness.scenarios import all_scenarios

    scenarios = tuple(args.scenario) if args.scenario else None
    known = all_scenarios()
    for name in scenarios or ():
        if name not in known:
            raise UsageError(f"--scenario {name}: unknown scenario (known: {', '.join(known)})")
    print(json.dumps(run_all(repeats=args.repeats, quick=args.quick, scenarios=scenarios),
                     indent=2))
    return 0
