"""The fault catalog as text: `robodoc-emu faults` and docs/faults.md, both from the registry."""

from __future__ import annotations

import inspect

from harness.faults import all_faults
from harness.faults.base import SAFETY_EVENTS, Fault
from harness.faults.spec import __doc__ as SPEC_DOC


def _default(v: object) -> str:
    return f"0x{v:03X}" if isinstance(v, int) and not isinstance(v, bool) and v > 255 else str(v)


def _doc(cls: type[Fault]) -> str:
    return " ".join(inspect.getdoc(cls).split())


def catalog_text() -> str:
    """The catalog for a terminal."""
    out = []
    for name, cls in all_faults().items():
        out.append(f"{name}: {cls.summary}")
        for p in cls.params():
            unit = f" [{p.unit}]" if p.unit else ""
            out.append(f"    {p.name}={_default(p.default)}  ({p.type_name}{unit}) {p.doc}")
    out.append("")
    out.append("spec: TYPE[:param=value,...][@TRIGGER]; TRIGGER t=S | phase=NAME[+S] | "
               "frame=ID[#N], then optionally ,for=S (default permanent)")
    return "\n".join(out) + "\n"


def faults_markdown() -> str:
    """docs/faults.md."""
    spec_doc = inspect.cleandoc(SPEC_DOC or "")
    lines = [
        "# Fault catalog",
        "",
        "Generated from the fault registry (`harness/faults/`) by `python -m harness.docgen`; "
        "do not edit. `robodoc-emu faults` prints the same list.",
        "",
        "Every fault acts on a wire or a hardware register (a bus hook, an encoder or DAC "
        "register, the A/D input, the dual-port memory, the relay, a board's timer, CPU or "
        "crystal, or the plant), never on a firmware variable.",
        "",
        "## Writing a fault",
        "",
        "```",
        *spec_doc.splitlines(),
        "```",
        "",
        "`robodoc-emu run move --fault 'encoder.stuck:axis=z@phase=lines'` (repeatable). "
        "`summary.json` lists each fault with its spec and the instants it was injected, "
        "cleared and detected; the event log has `fault_injected`, `fault_cleared` and "
        "`fault_detected` events (source `faults`).",
        "",
        "**Detection**: a fault is detected by the first event after it acted that names it "
        "(the column below); a fault with none listed is detected by the first of: "
        + ", ".join(f"`{k}`" for k in SAFETY_EVENTS) + ". The detection latency is the time "
        "from injection to that event.",
        "",
        "Third-party faults: a `Fault` subclass (a frozen dataclass of its parameters) "
        "registered by the `robodoc_emu.faults` entry-point group.",
        "",
        "## Catalog",
        "",
    ]
    for name, cls in all_faults().items():
        lines += [f"### `{name}`", "", _doc(cls), ""]
        params = cls.params()
        if params:
            lines += ["| parameter | type | default | unit | meaning |", "|---|---|---|---|---|"]
            for p in params:
                lines.append(f"| `{p.name}` | {p.type_name} | `{_default(p.default)}` | "
                             f"{p.unit or '-'} | {p.doc} |")
            lines.append("")
        matches = cls().detected_by()
        if matches:
            names = sorted({m.kind for m in matches})
            lines += ["Detected by (defaults): " + ", ".join(f"`{k}`" for k in names)
                      + " naming it.", ""]
    return "\n".join(lines)
