"""The performance benchmark: figures, never asserts.

- `system`: the whole emulator on the reference scenario, real-time factor (simulated seconds
  per wall second) and SimPy events per wall second, median over repeats;
- `bare_simpy`: in the same process, bare SimPy processes on an equivalent schedule (the
  boards' periodic timers plus the bus's events at the rate the system produced them), and the
  ratio of the system's event rate to it;
- `scenarios`: per scenario the same figures in one shape (sim_s, wall_s, rtf, events_per_s,
  baseline_events_per_s, efficiency = events_per_s / baseline_events_per_s);
- `bus`: saturated-bus micro-benchmark; `plant`: plant alone, 10 s sampled at 1 kHz.
"""

from __future__ import annotations

import statistics
import time
from typing import Any

import simpy

from emulator.clock import NS_PER_S


def _events_scheduled(env: simpy.Environment) -> int:
    # SimPy numbers every scheduled event from one counter; reading it costs one number.
    return next(env._eid)  # noqa: SLF001 - benchmark only


def bench_system(scenario: str = "move", repeats: int = 3, seed: int = 0) -> dict[str, Any]:
    """Run `scenario` `repeats` times without writing files; medians of RTF and event rate."""
    from emulator.can.frame import _stuffed_len
    from emulator.system import build_system
    from harness.run import RunSpec, configure
    from harness.scenarios.base import Operator

    rtfs, rates, walls = [], [], []
    sim_s = events = frames = 0
    for _ in range(repeats):
        _stuffed_len.cache_clear()  # each repeat pays for its frames, as a fresh run does
        sc, cfg = configure(RunSpec(scenario, seed))
        t0 = time.perf_counter()
        system = build_system(cfg, seed)
        proc = system.env.process(sc.script(Operator(system)))
        system.env.run(until=proc)
        wall = time.perf_counter() - t0
        sim_s = system.env.now / NS_PER_S
        events = _events_scheduled(system.env)
        frames = system.bus.frames_ok
        walls.append(wall)
        rtfs.append(sim_s / wall)
        rates.append(events / wall)
    return {"scenario": scenario, "repeats": repeats, "sim_s": sim_s,
            "wall_s_median": statistics.median(walls),
            "real_time_factor_median": statistics.median(rtfs),
            "events": events, "events_per_sim_s": events / sim_s,
            "events_per_wall_s_median": statistics.median(rates),
            "frames": frames, "frames_per_sim_s": frames / sim_s}


def _periodic(env: simpy.Environment, period_ns: int):
    while True:
        yield env.timeout(period_ns)


def bench_bare_simpy(sim_s: float, periods_ns: list[int], repeats: int = 3) -> dict[str, Any]:
    """Bare SimPy: one process per periodic source, nothing else, for `sim_s` seconds."""
    rates = []
    events = 0
    for _ in range(repeats):
        env = simpy.Environment()
        for p in periods_ns:
            env.process(_periodic(env, p))
        t0 = time.perf_counter()
        env.run(until=int(sim_s * NS_PER_S))
        wall = time.perf_counter() - t0
        events = _events_scheduled(env)
        rates.append(events / wall)
    return {"sim_s": sim_s, "processes": len(periods_ns), "events": events,
            "events_per_wall_s_median": statistics.median(rates)}


def equivalent_schedule(system_result: dict[str, Any]) -> list[int]:
    """The system's periodic sources: three 1 kHz servo timers, the SP's A/D timer and its
    conversion-complete event, the PC's 18.2 ms timer and its frame release, and the bus's two
    events per frame at the frame rate the system produced."""
    periods = [1_000_000] * 5 + [18_200_000] * 2
    bus_rate = 2.0 * system_result["frames_per_sim_s"]
    if bus_rate > 0:
        periods.append(int(NS_PER_S / bus_rate))
    return periods


def scenario_entry(system: dict[str, Any], bare: dict[str, Any]) -> dict[str, float]:
    """One scenario's figures: simulated and wall seconds, real-time factor, events per wall
    second, bare SimPy's on the equivalent schedule, and their ratio (the efficiency)."""
    rate = system["events_per_wall_s_median"]
    base = bare["events_per_wall_s_median"]
    return {"sim_s": system["sim_s"], "wall_s": system["wall_s_median"],
            "rtf": system["real_time_factor_median"], "events_per_s": rate,
            "baseline_events_per_s": base, "efficiency": rate / base}


def run_all(repeats: int = 3, quick: bool = False) -> dict[str, Any]:
    """Every figure, medians over `repeats` (`quick`: one repeat, a shorter bus run and no
    plant-alone figures)."""
    from harness.bench_bus import bench_saturated_bus

    repeats = 1 if quick else repeats
    out: dict[str, Any] = {"python": _python()}
    system = bench_system(repeats=repeats)
    out["system"] = system
    bare = bench_bare_simpy(system["sim_s"], equivalent_schedule(system), repeats=repeats)
    out["bare_simpy"] = bare
    entry = scenario_entry(system, bare)
    out["system_vs_bare_event_rate"] = entry["efficiency"]
    out["scenarios"] = {system["scenario"]: entry}
    if quick:
        return out
    out["bus"] = bench_saturated_bus(n_frames=20000, repeats=repeats)
    try:
        from harness.bench_plant import bench_plant
    except ImportError:
        pass
    else:
        out["plant"] = bench_plant()
    from harness.campaign.bench import campaign_runs_per_min

    out["campaign_runs_per_min"] = campaign_runs_per_min()
    return out


def _python() -> str:
    import platform

    return f"{platform.python_implementation()} {platform.python_version()}"
