"""Timing models of the PC's RT loop and the extra-traffic nodes, against independent
computations: the old half-normal formula, the distributions' own moments and tails, and
frame counts and bus time on the wire."""

from __future__ import annotations

import numpy as np
import pytest

from emulator.config import SystemConfig
from emulator.system import build_system
from emulator.timing import LATENCY_MODELS, RtTimerConfig, RtTiming
from emulator.traffic import TrafficConfig, bus_load
from harness.config import apply_overrides
from harness.errors import UsageError


def _timing(seed: int = 7, **kw) -> RtTiming:
    rng = np.random.default_rng(seed)
    return RtTiming(RtTimerConfig(**kw), rng, np.random.default_rng(seed + 1))


def test_default_halfnormal_draws_are_the_old_formula():
    """min + int(|N(0, std)|) per tick, from the same generator: the default trace stays."""
    t = _timing(latency_min_ns=5_000, latency_std_ns=20_000)
    ref = np.random.default_rng(7)
    want = [5_000 + int(abs(ref.normal(0.0, 20_000))) for _ in range(500)]
    assert [t.latency_ns(n) for n in range(500)] == want


def test_uniform_latency_is_flat_on_its_width():
    """U[0, W): inside the bounds, mean W/2 and variance W^2/12 within sampling error."""
    w = 10_000_000
    t = _timing(latency_model="uniform", latency_min_ns=0, latency_width_ns=w)
    x = np.array([t.latency_ns(n) for n in range(20_000)], dtype=float)
    assert x.min() >= 0 and x.max() < w
    assert x.mean() == pytest.approx(w / 2, rel=0.02)
    assert x.var() == pytest.approx(w * w / 12, rel=0.05)


def test_pareto_tail_follows_its_law():
    """Lomax(alpha) of scale s: P(L > k s) = (1 + k)^-alpha, heavier than any normal."""
    s, a = 1_000_000, 2.5
    t = _timing(latency_model="pareto", latency_min_ns=0, latency_std_ns=s, pareto_alpha=a)
    x = np.array([t.latency_ns(n) for n in range(40_000)], dtype=float)
    for k in (1.0, 3.0):
        assert np.mean(x > k * s) == pytest.approx((1 + k) ** -a, rel=0.1)


def test_normal_latency_is_clipped_at_zero():
    """N(mean, std) clipped: never negative, mean close to the requested one when far from 0."""
    t = _timing(latency_model="normal", latency_min_ns=0, latency_mean_ns=4_000_000,
                latency_std_ns=500_000)
    x = np.array([t.latency_ns(n) for n in range(10_000)], dtype=float)
    assert x.min() >= 0 and x.mean() == pytest.approx(4e6, rel=0.01)


def test_periodic_interference_hits_exactly_its_ticks():
    """Every `every`-th tick from `phase` is late by interference_ns more, the others not."""
    t = _timing(latency_model="none", latency_min_ns=1_000, interference_every=5,
                interference_phase=2, interference_ns=3_000_000)
    lat = [t.latency_ns(n) for n in range(20)]
    assert lat == [1_000 + (3_000_000 if n % 5 == 2 else 0) for n in range(20)]


def test_compute_variation_and_overruns():
    """compute + N(0, std) clipped at 0, plus overrun_ns with probability p."""
    t = _timing(compute_ns=1_000_000, compute_std_ns=100_000, overrun_prob=0.25,
                overrun_ns=30_000_000)
    x = np.array([t.compute_ns() for _ in range(20_000)], dtype=float)
    late = x > 10_000_000
    assert late.mean() == pytest.approx(0.25, abs=0.015)
    assert x[~late].mean() == pytest.approx(1e6, rel=0.01)
    assert x[~late].std() == pytest.approx(1e5, rel=0.05)
    assert _timing().compute_ns() == 1_500_000  # no variation: the fixed compute time


def test_every_model_is_settable_and_a_bad_one_is_named():
    """--set pc.rt.latency_model=NAME for each registered model; a wrong one names the key."""
    for name in LATENCY_MODELS:
        cfg = apply_overrides(SystemConfig(), {"pc.rt.latency_model": name})
        assert cfg.pc.rt.latency_model == name
    with pytest.raises(UsageError, match="pc.rt.latency_model"):
        apply_overrides(SystemConfig(), {"pc.rt.latency_model": "gamma"})
    with pytest.raises(UsageError, match="pc.rt.overrun_prob"):
        apply_overrides(SystemConfig(), {"pc.rt.overrun_prob": "1.5"})


def test_compute_draws_do_not_move_the_latency_stream():
    """Switching on compute variation leaves the SYNC instants (latency draws) unchanged
    until the first overrun (separate generators)."""
    def syncs(overrides: dict[str, str]) -> list[int]:
        system = build_system(apply_overrides(SystemConfig(), overrides), seed=3)
        out: list[int] = []
        system.bus.add_listener(lambda m: out.append(m.timestamp_ns)
                                if m.arbitration_id == 0x80 and not m.is_error_frame else None)
        system.run(400_000_000)
        return out
    a = syncs({})
    b = syncs({"pc.rt.compute_std_ns": "100000"})
    assert len(a) > 15 and a == b


def test_traffic_nodes_send_at_their_rate_through_the_bus():
    """A 1 ms source of 8 bytes: about one frame per ms on the wire, with its identifier and
    size, and the bus busier by at least the frames' bits."""
    cfg = apply_overrides(SystemConfig(), {"traffic.ids": "0x7F0,0x050",
                                           "traffic.period_ns": "1000000,5000000",
                                           "traffic.dlc": "8,2"})
    system = build_system(cfg, seed=1)
    seen: dict[int, list] = {0x7F0: [], 0x050: []}
    system.bus.add_listener(lambda m: seen[m.arbitration_id].append(m)
                            if m.arbitration_id in seen else None)
    system.run(200_000_000)
    assert len(system.bus.controllers) == 7  # 5 robot nodes + 2 sources
    assert 198 <= len(seen[0x7F0]) <= 201 and 38 <= len(seen[0x050]) <= 41
    assert {len(m.data) for m in seen[0x7F0]} == {8} and {len(m.data) for m in seen[0x050]} == {2}
    # at 1 Mbit/s: 8 bytes = 111 bits + stuffing per ms, 2 bytes = 63 bits per 5 ms
    assert bus_load(cfg.traffic, cfg.bus.bitrate) == pytest.approx(111e-3 + 63e-3 / 5)


def test_default_system_has_no_traffic_node():
    """No source configured: only the robot's five controllers (the default trace stays)."""
    assert len(build_system(SystemConfig(), seed=0).bus.controllers) == 5


@pytest.mark.parametrize("bad, key", [
    ({"traffic.ids": "0x80", "traffic.period_ns": "1000000", "traffic.dlc": "8"}, "traffic.ids"),
    ({"traffic.ids": "0x7F0", "traffic.period_ns": "1000000", "traffic.dlc": "9"},
     "traffic.dlc"),
    ({"traffic.ids": "0x7F0"}, "traffic"),
])
def test_bad_traffic_is_refused_naming_the_key(bad, key):
    """The robot's own identifiers, a DLC over 8 and unequal lists are refused."""
    with pytest.raises(UsageError, match=key):
        apply_overrides(SystemConfig(), bad)


def test_traffic_config_checks_directly():
    with pytest.raises(ValueError, match="period_ns"):
        TrafficConfig(ids=(0x7F0,), period_ns=(10,), dlc=(1,))
