"""Performance benchmark; prints JSON on stdout.

Measures, in one process: the whole system's real-time factor and event rate on the reference
scenario, bare SimPy on an equivalent schedule of periodic processes (and the ratio, printed
under "scenarios" with the rest of the scenario's figures), the saturated CAN bus in frames
per wall second, and the plant alone.  Medians over --repeat N.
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
                   help="one repeat of the scenario and bare SimPy only (no bus, no plant)")


def main(args: argparse.Namespace) -> int:
    if args.repeats < 1:
        raise UsageError(f"--repeat/--repeats {args.repeats}: must be at least 1")
    from harness.bench import run_all

    print(json.dumps(run_all(repeats=args.repeats, quick=args.quick), indent=2))
    return 0
