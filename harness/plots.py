"""PNG figures of a run (`run --plot`): tool-tip path, forces, servo following errors."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # files only, never a window
import matplotlib.pyplot as plt  # noqa: E402


def _series(system: Any, name: str):
    t, v = system.probes.series(name)
    return t / 1e9, v


def plot_run(system: Any, out_dir: Path) -> dict[str, str]:
    """Write the figures; returns {figure: file name}."""
    names = set(system.probes.names)
    files: dict[str, str] = {}
    if {"truth.tip_x_m", "truth.tip_y_m", "truth.tip_z_m"} <= names:
        t, x = _series(system, "truth.tip_x_m")
        _, y = _series(system, "truth.tip_y_m")
        _, z = _series(system, "truth.tip_z_m")
        fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.5))
        a1.plot(x * 1e3, y * 1e3, lw=0.8)
        a1.set(xlabel="x [mm]", ylabel="y [mm]", title="true tool tip, top view", aspect="equal")
        a2.plot(t, z * 1e3, lw=0.8)
        a2.set(xlabel="t [s]", ylabel="z [mm]", title="true tool tip height")
        fig.tight_layout()
        fig.savefig(out_dir / "tip.png", dpi=110)
        plt.close(fig)
        files["tip"] = "tip.png"
    if "truth.force_n" in names:
        fig, ax = plt.subplots(figsize=(9, 3.8))
        t, f = _series(system, "truth.force_n")
        ax.plot(t, f, lw=0.8, label="true contact force (plant)")
        if "PC.force_mag_n" in names:
            t2, f2 = _series(system, "PC.force_mag_n")
            ax.plot(t2, f2, lw=0.8, label="force the PC read from the DPM")
        ax.set(xlabel="t [s]", ylabel="|F| [N]", title="force")
        ax.legend(loc="upper right")
        fig.tight_layout()
        fig.savefig(out_dir / "force.png", dpi=110)
        plt.close(fig)
        files["force"] = "force.png"
    ferr = sorted(n for n in names if n.endswith(".ferr"))
    if ferr:
        fig, axes = plt.subplots(len(ferr), 1, figsize=(9, 1.6 * len(ferr)), sharex=True)
        for ax, n in zip(list(axes) if len(ferr) > 1 else [axes], ferr, strict=True):
            t, e = _series(system, n)
            ax.plot(t, e * 1e3, lw=0.7)
            ax.set_ylabel("mm" if ".z." in n else "mrad")
            ax.set_title(n, fontsize=8, loc="left")
        axes_list = list(axes) if len(ferr) > 1 else [axes]
        axes_list[-1].set_xlabel("t [s]")
        fig.suptitle("servo following error at SYNC (ACC firmware probes)")
        fig.tight_layout()
        fig.savefig(out_dir / "following_error.png", dpi=110)
        plt.close(fig)
        files["following_error"] = "following_error.png"
    return files
