"""The fault options of commands that run scenarios (`run`), in one place."""

from __future__ import annotations

import argparse


def add_fault_arguments(p: argparse.ArgumentParser) -> None:
    """`--fault SPEC` (repeatable)."""
    p.add_argument("--fault", action="append", default=[], metavar="SPEC",
                   help="inject a fault, TYPE[:param=value,...][@TRIGGER] with TRIGGER "
                        "t=S | phase=NAME[+S] | frame=ID[#N] and optionally ,for=S "
                        "(repeatable; robodoc-emu faults lists the types)")
