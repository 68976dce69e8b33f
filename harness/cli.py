"""`robodoc-emu`: the one entry point.  Each sub-command is a module in `harness.commands`
exposing `HELP` (one line), `add_arguments(parser)` and `main(args) -> int`."""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from harness.errors import UsageError
from plant.kernel_env import KernelChoiceError, kernel_choice

# name -> module; the order is the order of `robodoc-emu --help`.
COMMANDS: dict[str, str] = {
    "run": "harness.commands.run",
    "scenarios": "harness.commands.scenarios",
    "trace": "harness.commands.trace",
    "dbc": "harness.commands.dbc",
    "eds": "harness.commands.eds",
    "bench": "harness.commands.bench",
    "faults": "harness.commands.faults",
    "campaign": "harness.commands.campaign",
    "soak": "harness.commands.soak",
    "jitter": "harness.commands.jitter",
}


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # argparse exits 2 as well; keep it to one line
        self.print_usage(sys.stderr)
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="robodoc-emu",
        description="Discrete-event emulator of the ROBODOC controller: boards, CAN bus, "
        "dual-port memory and relay, closed around a physics plant.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name, modname in COMMANDS.items():
        # A listed command whose module is missing or broken is an installation error: let
        # the ImportError name it, rather than drop the command from --help.
        mod = importlib.import_module(modname)
        p = sub.add_parser(name, help=mod.HELP, description=mod.__doc__,
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        mod.add_arguments(p)
        p.set_defaults(_main=mod.main)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Parse, dispatch, and turn user errors into one line on stderr with exit code 2."""
    try:  # checked first: the plant chooses its step by this setting on first use, mid-run
        kernel_choice()
    except KernelChoiceError as exc:
        print(f"robodoc-emu: error: {exc}", file=sys.stderr)
        return 2
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "_main", None):
        parser.print_help()
        return 2
    try:
        rc = int(args._main(args) or 0)
        sys.stdout.flush()  # a closed pipe shows here, inside the policy below
        return rc
    except UsageError as exc:
        print(f"robodoc-emu {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("robodoc-emu: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # The one broken-pipe policy of every command (`robodoc-emu trace ... | head`): the
        # reader left, which is fine: exit 0 quietly.  stdout goes to /dev/null so that the
        # interpreter's final flush does not raise again.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    sys.exit(main())
