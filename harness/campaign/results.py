"""results.jsonl: one JSON line per finished run, appended and flushed run by run.

A line is written whole with one `write` and then fsync'ed, so a crash of the campaign can leave
at most one partial line at the end of the file; `open_for_resume` detects it and cuts it off
(that run is simply run again).  Lines hold only what the run determines (no wall times), so
the same campaign gives the same lines whatever the workers, the order or the interruptions.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from harness.errors import UsageError

RESULTS = "results.jsonl"
TIMINGS = "timings.jsonl"  # wall time per run (not deterministic, so not in results.jsonl)


def read_results(path: Path, repair: bool = False) -> tuple[list[dict[str, Any]], int]:
    """The complete lines of `path` and the number of bytes of a partial last line (cut off
    when `repair`).  A bad line other than the last is a UsageError."""
    if not path.exists():
        return [], 0
    data = path.read_bytes()
    lines = data.split(b"\n")
    tail = lines.pop()  # after the last newline: b"" when the file ends cleanly
    out = []
    partial = len(tail)
    for i, raw in enumerate(lines):
        try:
            out.append(json.loads(raw))
        except ValueError:
            if i == len(lines) - 1 and not tail:
                partial = len(raw) + 1  # a last line cut after a stray newline
                break
            raise UsageError(f"{path}: line {i + 1} is not a JSON result line") from None
    if partial and repair:
        with path.open("r+b") as f:
            f.truncate(len(data) - partial)
    return out, partial


class ResultWriter:
    """Appends result lines (and timing lines) durably."""

    def __init__(self, out_dir: Path) -> None:
        self._f = (out_dir / RESULTS).open("ab")
        self._t = (out_dir / TIMINGS).open("ab")

    def append(self, line: dict[str, Any], wall_s: float | None = None) -> None:
        self._f.write((json.dumps(line, sort_keys=True, default=_json) + "\n").encode())
        self._f.flush()
        os.fsync(self._f.fileno())
        if wall_s is not None:
            self._t.write((json.dumps({"run_id": line["run_id"], "wall_s": wall_s}) + "\n")
                          .encode())
            self._t.flush()

    def close(self) -> None:
        self._f.close()
        self._t.close()


def _json(o: Any) -> Any:
    if hasattr(o, "tolist"):
        return o.tolist()
    if isinstance(o, (set, tuple)):
        return list(o)
    return str(o)
