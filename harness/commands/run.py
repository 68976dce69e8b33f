"""Run one scenario and write its results.

SCENARIO is a built-in name (see `robodoc-emu scenarios`) or a TOML scenario file; with none,
the built-in default procedure runs.  The output directory receives summary.json, the CAN
trace (trace.log, candump -L, by default), timeseries.csv and, with --plot, PNG figures.

examples:
  robodoc-emu run                               the full procedure, results in runs/full-0
  robodoc-emu run move --seed 3 --out out/m3    a built-in scenario with another seed
  robodoc-emu run move --set pc.rt.latency_std_ns=100000 --set bus.bitrate=500000
  robodoc-emu run my-study.toml --trace-format pcap --plot
  robodoc-emu run move --fault 'encoder.offset:axis=z,counts=500@phase=lines+0.5'

exit status: 0 when the run completed or stopped safely as the oracles judge it, 1 for a hazard
or an emulator failure (harness_error), 2 for bad input.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
from pathlib import Path

from emulator.config import SystemConfig
from harness.config import apply_overrides, parse_set
from harness.errors import UsageError
from harness.faults.cli import add_fault_arguments
from harness.live import add_live_arguments, live_options
from harness.run import RunSpec, execute, split_overrides
from harness.scenarios import DEFAULT_SCENARIO

HELP = "run one scenario (default: the built-in full procedure) and write its results"
TRACE_FORMATS = ("log", "asc", "blf", "csv", "pcap")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", nargs="?", default=None,
                   help=f"built-in scenario name or scenario .toml file (default: "
                        f"{DEFAULT_SCENARIO})")
    p.add_argument("--seed", type=int, default=None, help="run seed (default 0, or the file's)")
    p.add_argument("--out", type=Path, default=None,
                   help="output directory (default runs/<scenario>-<seed>)")
    add_fault_arguments(p)
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a configuration value, e.g. bus.bitrate=500000 (repeatable)")
    p.add_argument("--trace-format", choices=TRACE_FORMATS, default="log",
                   help="also write the CAN trace in this format (trace.log, candump -L, is "
                        "always written)")
    p.add_argument("--plot", action="store_true", help="also write PNG figures")
    p.add_argument("--max-sim-s", type=float, default=None,
                   help="give up after this much simulated time (default 600)")
    add_live_arguments(p)


def main(args: argparse.Namespace) -> int:
    name, seed, max_sim = args.scenario or DEFAULT_SCENARIO, 0, 600.0
    overrides: list[tuple[str, object]] = []
    if args.scenario and (args.scenario.endswith(".toml") or Path(args.scenario).is_file()):
        from harness.scenario_file import load

        sf = load(Path(args.scenario))
        try:  # name the file in errors of its [set] table
            apply_overrides(SystemConfig(), split_overrides(dict(sf.overrides))[0])
        except UsageError as exc:
            raise UsageError(f"{sf.path}: [set] {exc}") from None
        name, overrides = sf.scenario, list(sf.overrides)
        seed = sf.seed if sf.seed is not None else seed
        max_sim = sf.max_sim_s or max_sim
    if args.seed is not None:
        if args.seed < 0:
            raise UsageError(f"--seed must be a non-negative integer, got {args.seed}")
        seed = args.seed
    if args.max_sim_s is not None:
        if args.max_sim_s <= 0:
            raise UsageError("--max-sim-s must be positive")
        max_sim = args.max_sim_s
    overrides += list(parse_set(args.set).items())
    spec = RunSpec(name, seed, tuple(overrides), tuple(args.fault), max_sim)
    out = args.out or Path("runs") / f"{name}-{seed}"
    extra = () if args.trace_format == "log" else (args.trace_format,)
    live = live_options(args)
    # With the trace streamed to stdout, the report goes to stderr and no progress bar is
    # drawn (tqdm itself stays off when stderr is not a terminal).
    streaming = live is not None and live.candump == "-"
    result = execute(spec, out, trace_formats=extra, plot=args.plot, live=live,
                     progress=not streaming)
    with contextlib.redirect_stdout(sys.stderr) if streaming else contextlib.nullcontext():
        return _report(result, name, seed, out)


def _report(result, name: str, seed: int, out: Path) -> int:
    rtf = result.sim_time_s / result.wall_time_s if result.wall_time_s else float("nan")
    print(f"{name} seed {seed}: {result.outcome}  sim {result.sim_time_s:.3f} s  "
          f"wall {result.wall_time_s:.2f} s  ({rtf:.1f}x real time)")
    for key, value in result.metrics.items():
        if isinstance(value, (int, float)):
            print(f"  {key}: {value:.4g}")
    from harness.scenarios import get as get_scenario

    lines = getattr(get_scenario(name)(), "summary_lines", None)
    if lines is not None:
        for line in lines(result.metrics):
            print(line)
    print(f"  results in {out}/ ({', '.join(result.files.values())}, summary.json)")
    if result.error:
        print(f"  error: {result.error}", file=sys.stderr)
    return 1 if result.outcome in ("hazard", "harness_error") else 0
