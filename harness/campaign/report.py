"""A campaign's summary: outcome counts by fault type and detection-latency percentiles, as
text, `summary.csv` and `summary.png`, computed from results.jsonl alone."""

from __future__ import annotations

import csv
from collections import Counter, defaultdict
from pathlib import Path
from typing import Any

import numpy as np

OUTCOMES = ("completed", "paused_recovered", "safe_stop", "hazard", "harness_error")
PERCENTILES = (50, 90, 100)


def summarise(lines: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per fault type (golden runs as `golden`), plus `all`."""
    groups: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for ln in lines:
        groups["golden" if ln.get("golden") else (ln.get("fault_type") or "?")].append(ln)
    rows = []
    for name in [*sorted(groups), "all"]:
        grp = lines if name == "all" else groups[name]
        counts = Counter(ln["outcome"] for ln in grp)
        lat = np.array([ln["detection_latency_s"] for ln in grp
                        if ln.get("detection_latency_s") is not None])
        injected = sum(ln.get("injected_at_s") is not None for ln in grp)
        row: dict[str, Any] = {"fault_type": name, "runs": len(grp),
                               **{o: counts.get(o, 0) for o in OUTCOMES},
                               "injected": injected, "detected": int(lat.size)}
        for p in PERCENTILES:
            row[f"latency_p{p}_ms"] = (round(float(np.percentile(lat, p)) * 1e3, 3)
                                       if lat.size else None)
        rows.append(row)
    return rows


def text(rows: list[dict[str, Any]]) -> str:
    cols = ["fault_type", "runs", *OUTCOMES, "detected",
            *(f"latency_p{p}_ms" for p in PERCENTILES)]
    heads = [c.replace("latency_", "lat_").replace("paused_recovered", "paused_rec")
             .replace("harness_error", "harn_err") for c in cols]
    table = [heads] + [["-" if r[c] is None else str(r[c]) for c in cols] for r in rows]
    widths = [max(len(row[i]) for row in table) for i in range(len(cols))]
    return "\n".join("  ".join(cell.ljust(w) if i == 0 else cell.rjust(w)
                               for i, (cell, w) in enumerate(zip(row, widths, strict=True)))
                     for row in table) + "\n"


def write(out_dir: Path, lines: list[dict[str, Any]]) -> dict[str, Path]:
    """summary.csv, summary.png and summary.txt in out_dir."""
    rows = summarise(lines)
    csv_path = out_dir / "summary.csv"
    with csv_path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    txt = out_dir / "summary.txt"
    txt.write_text(text(rows))
    png = out_dir / "summary.png"
    _plot(rows, png)
    return {"csv": csv_path, "txt": txt, "png": png}


def _plot(rows: list[dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [r for r in rows if r["fault_type"] != "all"]
    names = [r["fault_type"] for r in rows]
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(13, max(3.0, 0.32 * len(rows) + 1.5)),
                                  sharey=True)
    left = np.zeros(len(rows))
    colours = ("tab:green", "tab:olive", "tab:blue", "tab:red", "tab:gray")
    for outcome, colour in zip(OUTCOMES, colours, strict=True):
        vals = np.array([r[outcome] for r in rows], dtype=float)
        ax.barh(names, vals, left=left, color=colour, label=outcome)
        left += vals
    ax.set_xlabel("runs")
    ax.legend(loc="lower right", fontsize=7)
    ax.invert_yaxis()
    p50 = [r["latency_p50_ms"] or 0.0 for r in rows]
    pmax = [r["latency_p100_ms"] or 0.0 for r in rows]
    ax2.barh(names, pmax, color="tab:orange", alpha=0.4, label="max")
    ax2.barh(names, p50, color="tab:orange", label="median")
    ax2.set_xscale("symlog", linthresh=1.0)
    ax2.set_xlabel("detection latency (ms)")
    ax2.legend(loc="lower right", fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
