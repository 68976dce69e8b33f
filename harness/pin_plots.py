"""The pin-finding figure of a run (`run --plot` of `full`): each found pin's error against
the plant's true seat, per axis and in total (plant ground truth)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # files only, never a window
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def plot_pins(system: Any, out_dir: Path) -> dict[str, str]:
    """Write pin_errors.png (found minus true seat, mm); {} when no pin was found."""
    found = [e.details for e in system.events.events
             if e.kind == "pin_found" and e.source == "PC"]
    if not found:
        return {}
    seats = system.truth().pin_seats_m
    err = np.array([(np.asarray(f["centre_m"]) - np.asarray(seats[i])) * 1e3
                    for i, f in enumerate(found)])
    idx = np.arange(len(err))
    fig, ax = plt.subplots(figsize=(7, 4))
    w = 0.2
    for k, name in enumerate("xyz"):
        ax.bar(idx + (k - 1.5) * w, err[:, k], w, label=f"{name} (base frame)")
    ax.bar(idx + 1.5 * w, np.linalg.norm(err, axis=1), w, color="k", label="|error|")
    ax.axhline(0.0, color="0.5", lw=0.6)
    ax.set(xticks=idx, xticklabels=[f"pin {i + 1}" for i in idx], ylabel="error [mm]",
           title="pins found by ball-in-cone against the true seats")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out_dir / "pin_errors.png", dpi=110)
    plt.close(fig)
    return {"pin_errors": "pin_errors.png"}
