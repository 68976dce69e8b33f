"""Pages of docs/ generated from the definitions in code, so they never drift.

`python -m harness.docgen` rewrites them; tests fail when a committed page is stale.
"""

from __future__ import annotations

from pathlib import Path

from firmware import dpm_map as dm

DOCS = Path(__file__).resolve().parents[1] / "docs"


def dpm_markdown() -> str:
    """docs/dpm.md from `firmware.dpm_map`."""
    lines = [
        "# Dual-port memory map",
        "",
        "Generated from `firmware/dpm_map.py` by `python -m harness.docgen`; do not edit.",
        "",
        f"16-bit words, {dm.DPM_WORDS} words, {dm.N_SEMAPHORES} hardware semaphores. "
        f"Semaphore {dm.SEM_FORCE} guards the force block. Timing model (per-port access "
        "time, commit instants, torn blocks): `docs/boards.md`.",
        "",
        "| word | words | name | written by | meaning |",
        "|---|---|---|---|---|",
    ]
    for addr, n, name, writer, meaning in dm.MAP:
        lines.append(f"| 0x{addr:03X} | {n} | `{name}` | {writer} | {meaning} |")
    lines += [
        "",
        "The SP publishes a block after every A/D conversion, holding the semaphore: "
        "`FORCE_SEQ_END`, then time, raw and scaled words, then `FORCE_SEQ`. The PC reads "
        f"words 0x000..0x{dm.FORCE_READ_LEN - 1:03X} in one ascending read under the "
        "semaphore; the block is consistent iff `FORCE_SEQ == FORCE_SEQ_END`, and stale when "
        "`FORCE_SEQ` has not changed since the last tick.",
        "",
    ]
    return "\n".join(lines)


def faults_markdown() -> str:
    """docs/faults.md from the fault registry."""
    from harness.faults.doc import faults_markdown as page

    return page()


PAGES = {"dpm.md": dpm_markdown, "faults.md": faults_markdown}


def main() -> None:
    for name, fn in PAGES.items():
        (DOCS / name).write_text(fn(), encoding="utf-8", newline="\n")
        print(f"wrote docs/{name}")


if __name__ == "__main__":
    main()
