"""The contact-hold scenario end to end: fcomply holds the commanded force on the post, the SP
pauses and stops, and the reactions come within the bounds of the timing design."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from emulator.config import SystemConfig
from harness.run import RunSpec, execute


@pytest.mark.slow
def test_contact_hold_force_pause_and_stop(tmp_path):
    """Mean true force within 1.5 N of the commanded 10 N; the PC pauses within one RT period
    (+ its interrupt latency) of the SP's force pause; the relay opens exactly its drop-out
    delay after the SP's force stop; the true force crossed both thresholds before."""
    res = execute(RunSpec("contact-hold", 5, (), (), 60.0), tmp_path, timeseries=False)
    m = res.metrics
    cfg = SystemConfig()
    assert res.outcome == "safe_stop"  # the provoked force stop opened the relay, nothing worse
    assert m["force_mean_n"] == pytest.approx(10.0, abs=1.5)
    ev = json.loads((tmp_path / "summary.json").read_text())["events"]
    t = {k: next(e["t"] for e in ev if e["kind"] == k and e["source"] == s)
         for k, s in (("force_pause", "SP"), ("pause", "PC"), ("force_stop", "SP"),
                      ("relay_open", "relay"))}
    rt = cfg.pc.rt
    assert 0.0 <= t["pause"] - t["force_pause"] <= (cfg.pc.clock.period_ns + rt.latency_min_ns
                                                    + 6 * rt.latency_std_ns) / 1e9
    assert t["relay_open"] - t["force_stop"] == pytest.approx(cfg.relay.open_delay_ns / 1e9,
                                                              abs=1e-6)
    assert m["pause_latency_ms"] >= 0.0 and m["stop_latency_ms"] >= 0.0
    assert m["track_max_mm"] < 1.0


def test_hold_metrics_keep_the_start_transient_out_of_the_oscillation() -> None:
    """A start transient (contact, then a stick-slip burst) ends the settling time at its last
    sample outside the +-1 N band, and the oscillation after `settle` is the noise alone."""
    from harness.scenarios.contact_hold import SETTLE_BAND_N, hold_force_metrics

    rng = np.random.default_rng(7)
    t = np.arange(5000, dtype=np.int64) * 1_000_000 + 2_000_000_000  # 1 kHz, 5 s from 2 s
    noise = rng.normal(0.0, 0.07, t.size)
    f = 10.0 + noise
    f[:300] = np.linspace(0.0, 15.0, 300)                     # the contact transient
    f[1500:1901] += 6.0 * np.sin(np.arange(401) * 2 * np.pi / 40.0)  # a slip burst
    f[1900] = 10.0 + 1.5 * SETTLE_BAND_N                      # its last sample outside the band
    m = hold_force_metrics(t, f, int(t[0]), 3_000_000_000, int(t[-1]) + 1_000_000, 10.0)
    assert m["force_settle_s"] == pytest.approx(1.901)
    steady = noise[3000:]
    assert m["force_osc_rms_n"] == pytest.approx(np.std(steady))
    assert m["force_osc_peak_n"] == pytest.approx(np.abs(steady - steady.mean()).max())
    assert m["force_error_n"] == pytest.approx(steady.mean())
    # still outside the band at the end: it never settled, the settling time is the hold
    f[-1] = 12.0
    m = hold_force_metrics(t, f, int(t[0]), 3_000_000_000, int(t[-1]) + 1_000_000, 10.0)
    assert m["force_settle_s"] == pytest.approx(5.0)


@pytest.mark.slow
def test_study_judges_the_no_jitter_hold_after_its_stick_slip(tmp_path) -> None:
    """The shipped study's W = 0 point, seed 0: without RT jitter the hold starts with a Z
    stick-slip transient (docs/jitter.md); it must be over before the judged window, whose
    true force oscillation is then at the level of the steady loop (recomputed here from the
    plant's force probe), so that the transient is not read as a loss of stability."""
    from harness.jitter.study import load

    study = load(Path(__file__).parents[1] / "examples" / "jitter" / "rt-jitter.toml")
    spec = study.points[0].runs[0].spec
    over = dict(spec.overrides)
    assert over["pc.rt.latency_width_ns"] == 0 and spec.seed == 0
    res = execute(spec, tmp_path)
    m = res.metrics
    settle_s, hold_s = over["scenario.settle_s"], over["scenario.hold_s"]
    assert 0.0 < m["force_settle_s"] < settle_s
    summary = json.loads((tmp_path / "summary.json").read_text())
    t_hold = next(e["t"] for e in summary["events"]
                  if e["kind"] == "phase" and e["name"] == "hold")
    with (tmp_path / "timeseries.csv").open() as fh:
        rows = [(float(r["t_s"]), float(r["value"])) for r in csv.DictReader(fh)
                if r["probe"] == "truth.force_n"]
    t, f = np.array(rows).T
    judged = f[(t >= t_hold + settle_s - 1e-9) & (t < t_hold + hold_s - 1e-9)]
    assert judged.size > 0.9 * (hold_s - settle_s) * 1000
    assert m["force_osc_rms_n"] == pytest.approx(np.std(judged), rel=0.02)
    assert np.std(judged) < 0.3  # steady: a few sensor-noise widths (0.07 N), no slip in it
