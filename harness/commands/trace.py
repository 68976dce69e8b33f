"""Read a CAN trace in any python-can format (.log candump -L, .asc, .blf, .csv, .trc, .pcap
...), chosen by extension.  Prints the frames candump-style, `(timestamp) channel ID#DATA`,
optionally filtered (candump syntax: ID:MASK matches, ID~MASK inverts; several filters are
OR-ed) and decoded with the product's DBC; --stats prints per-ID counts, periods and jitter,
error frames and bus load per window; --convert OUT writes the (filtered) frames to another
format by OUT's extension (.log .asc .blf .csv .pcap)."""

from __future__ import annotations

import argparse
import sys

from harness.errors import UsageError

HELP = "read, filter, decode, measure and convert a CAN trace"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", metavar="FILE", help="trace file; format by extension")
    parser.add_argument("--filter", action="append", default=[], metavar="ID:MASK",
                        help="candump filter, hex: 181:7FF, 700~780, 12345678:1FFFFFFF "
                        "(repeatable; a frame passes if any filter matches)")
    parser.add_argument("--decode", action="store_true",
                        help="decode each frame with the DBC and print signal values")
    parser.add_argument("--stats", action="store_true",
                        help="print statistics instead of the frames")
    parser.add_argument("--window", type=float, default=1.0, metavar="S",
                        help="bus-load window in seconds (default 1)")
    parser.add_argument("--bitrate", type=int, default=1_000_000, metavar="BIT/S",
                        help="bit rate for bus load (default 1000000)")
    parser.add_argument("--convert", metavar="OUT",
                        help="write the frames to OUT (.log .asc .blf .csv .pcap) "
                        "instead of printing them")


def main(args: argparse.Namespace) -> int:
    from harness.trace import (
        apply_filters,
        compute_stats,
        decode_line,
        format_stats,
        parse_filter,
        read_trace,
    )
    from harness.tracewriter import CandumpLogWriter, TraceWriter

    filters = [parse_filter(f) for f in args.filter]
    if args.window <= 0:
        raise UsageError(f"--window must be a positive number of seconds, got {args.window}")
    if args.bitrate <= 0:
        raise UsageError(f"--bitrate must be positive, got {args.bitrate}")
    msgs = apply_filters(read_trace(args.file), filters)

    if args.convert:
        writer = TraceWriter(args.convert)
        try:
            for msg in msgs:
                writer(msg)
        finally:
            writer.close()
        print(f"wrote {writer.count} frames to {args.convert}", file=sys.stderr)
        return 0
    if args.stats:
        format_stats(compute_stats(msgs, args.window, args.bitrate), sys.stdout)
        return 0

    # python-can's candump -L writer does the formatting; it writes to stdout, which it must
    # not close, so it is never stopped.
    out = CandumpLogWriter(sys.stdout, channel="can0")
    for msg in msgs:  # a reader that leaves (`| head`): harness.cli's broken-pipe policy
        out(msg)
        if args.decode:
            line = decode_line(msg)
            if line:
                sys.stdout.write(f"    {line}\n")
    return 0
