"""List the fault catalog: every fault type with its parameters, types, defaults and units.

examples:
  robodoc-emu faults
  robodoc-emu faults --markdown > docs/faults.md
  robodoc-emu run move --fault 'encoder.stuck:axis=z,which=redundant@phase=lines+0.5'
"""

from __future__ import annotations

import argparse

HELP = "list the fault catalog with parameters"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--markdown", action="store_true", help="print docs/faults.md instead")


def main(args: argparse.Namespace) -> int:
    from harness.faults.doc import catalog_text, faults_markdown

    print(faults_markdown() if args.markdown else catalog_text(), end="")
    return 0
