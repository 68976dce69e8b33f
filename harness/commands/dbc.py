"""Export the CAN matrix (firmware/canmatrix.py) as a DBC file, or as the Markdown page
docs/can-matrix.md with --markdown.  Writes to stdout unless -o FILE is given."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from harness.errors import UsageError

HELP = "export the CAN matrix as DBC (or Markdown with --markdown)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("-o", "--output", metavar="FILE", help="write here instead of stdout")
    parser.add_argument("--markdown", action="store_true",
                        help="write the Markdown page (docs/can-matrix.md) instead of DBC")


def main(args: argparse.Namespace) -> int:
    from harness.dbc import can_matrix_markdown, dbc_text

    text = can_matrix_markdown() if args.markdown else dbc_text()
    if not args.output:
        sys.stdout.write(text)
        return 0
    try:
        # newline="\n": the DBC and the docs page are the same bytes on every platform.
        Path(args.output).write_text(text, encoding="utf-8", newline="\n")
    except OSError as exc:
        raise UsageError(f"cannot write {args.output}: {exc.strerror or exc}") from None
    return 0
