"""Export a node's CANopen object dictionary as an EDS file (CiA 306).

NODE is a node name (ACC1, ACC2, ACC3, SP, PC) or id (1..5), or `all` (one file per node,
named acc1.eds ... pc.eds, in the directory given by -o, default the current one).  The EDS
loads in CANopen tools, e.g. python's `canopen` library: network.add_node(1, "acc1.eds").

examples:
  robodoc-emu eds ACC1 -o acc1.eds
  robodoc-emu eds all -o eds/
  robodoc-emu eds SP --set sp.firmware.stop_threshold_n=80
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from harness.errors import UsageError

HELP = "export a node's CANopen object dictionary as an EDS file"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("node", metavar="NODE", help="ACC1, ACC2, ACC3, SP, PC, 1..5 or all")
    parser.add_argument("-o", "--output", metavar="FILE",
                        help="write here instead of stdout (a directory for `all`)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="configuration override, as for `run` (repeatable)")


def _node_id(text: str) -> int:
    from firmware import canmatrix as cm

    by_name = {name.lower(): n for n, name in cm.NODE_NAMES.items()}
    if text.lower() in by_name:
        return by_name[text.lower()]
    if text.isdigit() and int(text) in cm.NODE_NAMES:
        return int(text)
    raise UsageError(f"NODE {text!r}: expected one of {', '.join(cm.NODE_NAMES.values())}, "
                     f"an id 1..{max(cm.NODE_NAMES)} or all")


def main(args: argparse.Namespace) -> int:
    from emulator.config import SystemConfig
    from harness.config import apply_overrides, parse_set
    from harness.eds import eds_text, node_dictionaries

    cfg = apply_overrides(SystemConfig(), parse_set(args.set))  # validated section by section
    dicts = node_dictionaries(cfg)
    if args.node.lower() == "all":
        out = Path(args.output or ".")
        try:
            out.mkdir(parents=True, exist_ok=True)
            for d in dicts.values():
                (out / f"{d.name.lower()}.eds").write_text(eds_text(d, cfg.bus.bitrate),
                                                          encoding="ascii", newline="")
        except OSError as exc:
            raise UsageError(f"cannot write to {out}: {exc.strerror or exc}") from None
        return 0
    text = eds_text(dicts[_node_id(args.node)], cfg.bus.bitrate)
    if not args.output:
        sys.stdout.write(text)
        return 0
    try:
        Path(args.output).write_text(text, encoding="ascii", newline="")
    except OSError as exc:
        raise UsageError(f"cannot write {args.output}: {exc.strerror or exc}") from None
    return 0
