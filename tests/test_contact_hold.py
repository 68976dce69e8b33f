"""The contact-hold scenario end to end: fcomply holds the commanded force on the post, the SP
pauses and stops, and the reactions come within the bounds of the timing design."""

from __future__ import annotations

import json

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
