"""The command-line options of every command that drives the campaign runner (`campaign`,
`jitter`): the file, where results go, local workers or a Dask scheduler, resume, progress."""

from __future__ import annotations

import argparse
from pathlib import Path

from harness.errors import UsageError


def add_runner_arguments(p: argparse.ArgumentParser, what: str, out_default: str) -> None:
    """The shared options; `what` names the file's kind ("campaign", "study"), `out_default`
    the default output directory as the help shows it."""
    p.add_argument("file", type=Path, help=f"{what} .toml file")
    p.add_argument("--out", type=Path, default=None,
                   help=f"output directory (default {out_default})")
    p.add_argument("--workers", type=int, default=None,
                   help="local worker processes (default: the CPU count)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on a Dask distributed scheduler, e.g. tcp://host:8786")
    p.add_argument("--resume", action="store_true",
                   help=f"finish the {what} in --out: skip the runs already in results.jsonl")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def check_runner_arguments(args: argparse.Namespace) -> None:
    """Refuse what the shared options cannot mean together (a UsageError naming them)."""
    if args.workers is not None and args.workers < 1:
        raise UsageError("--workers must be at least 1")
    if args.workers is not None and args.scheduler:
        raise UsageError("--workers and --scheduler are exclusive (the cluster has its own)")
