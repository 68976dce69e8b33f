"""Campaign throughput for `robodoc-emu bench`: runs per minute of a small `jog` campaign on
1 and 2 local workers (wall time of the runner, golden run included, fresh directory each)."""

from __future__ import annotations

import tempfile
from pathlib import Path

BENCH_CAMPAIGN = """
name = "bench"
scenario = "jog"
seeds = [0]
triggers = ["phase=jog_out+0.3", "phase=jog_back+0.2"]
[[faults]]
type = "encoder.offset"
params = { counts = 300 }
[[faults]]
type = "can.bit_error"
params = { sender = "ACC1", probability = 0.3 }
[[faults]]
type = "adc.noise"
"""


def campaign_runs_per_min(workers: tuple[int, ...] = (1, 2)) -> dict[str, float]:
    """{"1": runs/min, "2": runs/min}: the same 7-run campaign on each worker count."""
    from harness.campaign.plan import load
    from harness.campaign.runner import run_campaign

    out: dict[str, float] = {}
    with tempfile.TemporaryDirectory(prefix="robodoc-bench-") as tmp:
        f = Path(tmp) / "bench.toml"
        f.write_text(BENCH_CAMPAIGN)
        campaign = load(f)
        for n in workers:
            run = run_campaign(campaign, Path(tmp) / f"w{n}", workers=n, progress=False)
            out[str(n)] = round(run.ran / run.wall_s * 60.0, 2)
    return out
