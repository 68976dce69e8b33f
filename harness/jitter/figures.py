"""Figures of a jitter study (PNG): each metric against the first swept parameter, every seed
as a dot and the seed mean as a line (one line per value of a second sweep), and histograms
of the SYNC-to-set-point latency and the reaction latencies per point."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from harness.jitter.results import PointResult  # noqa: E402
from harness.jitter.study import Study  # noqa: E402

PANELS = (("force_osc_rms_n", "force oscillation RMS (N)"),
          ("force_osc_peak_n", "force oscillation peak (N)"),
          ("force_settle_s", "force settling time, +-1 N (s)"),
          ("track_rms_mm", "tracking error RMS (mm)"),
          ("pause_latency_ms", "pause reaction latency (ms)"),
          ("stop_latency_ms", "stop reaction latency (ms)"),
          ("sync_pdo_ms", "SYNC to set-point latency p99 (ms)"),
          ("rt_overruns", "RT overruns per run"))


def _xlabel(study: Study) -> str:
    s = study.sweeps[0]
    return f"{s.label} ({s.unit})" if s.unit else s.label


def _groups(study: Study, results: list[PointResult]) -> list[tuple[str, list[PointResult]]]:
    """Points grouped by the second sweep's value (one group when there is one sweep)."""
    if len(study.sweeps) == 1:
        return [("", results)]
    s2 = study.sweeps[1]
    out = []
    for v in s2.values:
        label = f"{s2.label} = {s2.shown(v):g} {s2.unit}".strip()
        out.append((label, [r for r in results if r.point.values[1] == v]))
    return out


def metrics_figure(study: Study, results: list[PointResult], path: Path) -> Path:
    """metrics.png: a panel per metric against the first swept parameter."""
    sw = study.sweeps[0]
    fig, axes = plt.subplots(2, 4, figsize=(18, 8), constrained_layout=True)
    for ax, (name, title) in zip(axes.flat, PANELS, strict=True):
        for gi, (label, group) in enumerate(_groups(study, results)):
            color = f"C{gi}"
            xs, means = [], []
            for r in group:
                x = sw.shown(r.point.values[0])
                if name == "sync_pdo_ms":
                    vals = (np.array([np.percentile(r.sync_pdo_ms, 99)])
                            if r.sync_pdo_ms.size else np.zeros(0))
                else:
                    vals = r.metric(name)
                    vals = vals[np.isfinite(vals)]
                if vals.size:
                    ax.plot(np.full(vals.size, x), vals, "o", ms=4, alpha=0.5, color=color)
                    xs.append(x)
                    means.append(float(vals.mean()))
            ax.plot(xs, means, "-", lw=1.8, color=color, label=label or "seed mean")
        if name == "force_osc_rms_n" and study.unstable_rms_n is not None:
            ax.axhline(study.unstable_rms_n, color="0.4", ls="--", lw=1,
                       label=f"unstable above {study.unstable_rms_n:g} N")
        ax.set_xlabel(_xlabel(study))
        ax.set_ylabel(title)
        ax.grid(True, alpha=0.3)
    axes.flat[0].legend(fontsize=8)
    fig.suptitle(f"{study.name}: {study.scenario}, {len(study.seeds)} seeds per point "
                 "(dots: seeds, line: mean)")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def latency_figure(study: Study, results: list[PointResult], path: Path) -> Path:
    """latency.png: SYNC-to-set-point latency histogram per point, and reaction latencies."""
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(14, 5), constrained_layout=True)
    for r in results:
        if not r.sync_pdo_ms.size:
            continue
        label = ", ".join(f"{s.shown(v):g} {s.unit}".strip()
                          for s, v in zip(study.sweeps, r.point.values, strict=True))
        a1.hist(r.sync_pdo_ms, bins=60, histtype="step", lw=1.4, label=label)
    a1.set_yscale("log")
    a1.set_xlabel("SYNC to set-point RPDO latency (ms)")
    a1.set_ylabel("frames")
    a1.legend(fontsize=7, title=_xlabel(study), title_fontsize=8)
    a1.grid(True, alpha=0.3)
    sw = study.sweeps[0]
    for name, marker in (("pause_latency_ms", "o"), ("stop_latency_ms", "s")):
        xs, ys = [], []
        for r in results:
            v = r.metric(name)
            v = v[np.isfinite(v)]
            xs += [sw.shown(r.point.values[0])] * v.size
            ys += list(v)
        a2.plot(xs, ys, marker, alpha=0.6, label=name.replace("_latency_ms", ""))
    a2.set_xlabel(_xlabel(study))
    a2.set_ylabel("reaction latency, true force crossing to reaction (ms)")
    a2.legend()
    a2.grid(True, alpha=0.3)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write(study: Study, results: list[PointResult], out_dir: Path) -> dict[str, Path]:
    return {"metrics": metrics_figure(study, results, out_dir / "metrics.png"),
            "latency": latency_figure(study, results, out_dir / "latency.png")}
