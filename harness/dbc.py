"""Export of the CAN matrix (`firmware.canmatrix`) as a cantools database, DBC text and
the Markdown page `docs/can-matrix.md`.

Everything here is derived from `firmware.canmatrix.MESSAGES`, so the DBC, the docs and the
firmware's codecs cannot disagree.
"""

from __future__ import annotations

from functools import lru_cache

from cantools.database.can import Database, Message, Node, Signal
from cantools.database.conversion import BaseConversion

from firmware import canmatrix as cm

# Node order of the DBC's BU_ line: the master first, then the boards by node id.
NODE_ORDER = ("PC", "ACC1", "ACC2", "ACC3", "SP")
NODE_COMMENTS = {
    "PC": "Industrial PC: real-time loop, NMT master and SYNC producer",
    "ACC1": "Axis control card 1: theta1, theta2",
    "ACC2": "Axis control card 2: z, roll",
    "ACC3": "Axis control card 3: pitch, cutter spindle",
    "SP": "Safety Processor: force sensor, redundant encoders, relay",
}
DBC_VERSION = "robodoc-emulator CAN matrix"


def _signal(sig: cm.Signal, receivers: tuple[str, ...]) -> Signal:
    conversion = BaseConversion.factory(
        scale=sig.scale, offset=sig.offset, choices=dict(sig.choices) or None
    )
    return Signal(
        name=sig.name,
        start=sig.start,
        length=sig.length,
        byte_order="little_endian",
        is_signed=sig.signed,
        conversion=conversion,
        minimum=sig.minimum,
        maximum=sig.maximum,
        unit=sig.unit or None,
        comment=sig.comment or None,
        receivers=list(receivers),
    )


def _message(msg: cm.MessageDef) -> Message:
    return Message(
        frame_id=msg.frame_id,
        name=msg.name,
        length=msg.length,
        signals=[_signal(s, msg.receivers) for s in msg.signals],
        comment=msg.comment or None,
        senders=[msg.sender],
        # cantools writes cycle_time as the GenMsgCycleTime attribute (with its BA_DEF_).
        cycle_time=msg.cycle_time_ms,
        is_extended_frame=False,
    )


@lru_cache(maxsize=1)
def database() -> Database:
    """The CAN matrix as a cantools database (built once; treat it as read-only)."""
    nodes = [Node(n, comment=NODE_COMMENTS[n]) for n in NODE_ORDER]
    return Database(messages=[_message(m) for m in cm.MESSAGES], nodes=nodes,
                    version=DBC_VERSION)


def dbc_text() -> str:
    """The CAN matrix as DBC text (deterministic: same matrix, same bytes)."""
    return database().as_dbc_string()


def _fmt_num(x: float) -> str:
    return f"{x:g}"


def _range(sig: cm.Signal) -> str:
    return f"{_fmt_num(sig.minimum)} .. {_fmt_num(sig.maximum)}"


def can_matrix_markdown() -> str:
    """The CAN matrix as the Markdown page committed as `docs/can-matrix.md`."""
    out = [
        "# CAN matrix",
        "",
        "Generated from `firmware/canmatrix.py` by `robodoc-emu dbc --markdown -o "
        "docs/can-matrix.md`; do not edit by hand (a test compares this file with the "
        "generated text). The same definition is exported as DBC by `robodoc-emu dbc`.",
        "",
        "Classic CAN 2.0A, 11-bit identifiers from the CANopen predefined connection set "
        "(CiA 301). All signals are little-endian (Intel); the start bit is the bit number of "
        "the signal's least significant bit (bit 0 = LSB of byte 0). "
        "Physical value = raw * scale + offset.",
        "",
        "## Nodes",
        "",
        "| node | node id | role |",
        "|---|---|---|",
    ]
    ids = {name: nid for nid, name in cm.NODE_NAMES.items()}
    for n in NODE_ORDER:
        out.append(f"| {n} | {ids[n]} | {NODE_COMMENTS[n]} |")
    out += [
        "",
        "## Messages",
        "",
        "| id | name | dlc | sender | receivers | cycle | comment |",
        "|---|---|---|---|---|---|---|",
    ]
    for m in cm.MESSAGES:
        cycle = f"{m.cycle_time_ms} ms" if m.cycle_time_ms else "event"
        out.append(f"| 0x{m.frame_id:03X} | {m.name} | {m.length} | {m.sender} | "
                   f"{', '.join(m.receivers) or '-'} | {cycle} | {m.comment} |")
    for m in cm.MESSAGES:
        out += [
            "",
            f"### 0x{m.frame_id:03X} {m.name}",
            "",
            m.comment + "." if m.comment else "",
            "",
            "| signal | start | bits | signed | scale | offset | unit | range | values | "
            "comment |",
            "|---|---|---|---|---|---|---|---|---|---|",
        ]
        for s in m.signals:
            values = ", ".join(f"{v}={t}" for v, t in s.choices)
            out.append(f"| {s.name} | {s.start} | {s.length} | {'yes' if s.signed else 'no'} "
                       f"| {_fmt_num(s.scale)} | {_fmt_num(s.offset)} | {s.unit} | "
                       f"{_range(s)} | {values} | {s.comment} |")
    return "\n".join(line for line in out) + "\n"
