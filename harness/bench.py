"""The performance benchmark: figures, never asserts.

- `scenarios`: per scenario (`move`, `mill`, `full`) the whole emulator's simulated seconds,
  wall and CPU seconds, real-time factor and SimPy events per wall second (medians over
  repeats), the same figures of bare SimPy on the design's schedule of board instants
  (`design_schedule`), and two ratios: `efficiency` (bare SimPy's wall time over the system's
  for the same simulated time: the cost of the model over the cost of its schedule alone) and
  `efficiency_events` (events per wall second over bare SimPy's, the earlier definition);
- `system`, `bare_simpy`, `system_vs_bare_event_rate`: the first scenario's raw figures;
- `bus`: saturated-bus micro-benchmark; `plant`: plant alone, 10 s sampled at 1 kHz.

The system and bare SimPy alternate repeat by repeat, so both see the same machine load.
"""

from __future__ import annotations

import statistics
import sys
import time
from typing import Any

import simpy

from emulator.clock import NS_PER_S

SCENARIOS = ("move", "mill", "full")


def _events_scheduled(env: simpy.Environment) -> int:
    # SimPy numbers every scheduled event from one counter; reading it costs one number.
    return next(env._eid)  # noqa: SLF001 - benchmark only


def run_system(scenario: str = "move", seed: int = 0) -> dict[str, Any]:
    """One run of `scenario` without writing files: simulated s, wall s, CPU s, events, the
    bus's frames and the design's periodic board instants (`design_schedule`)."""
    from emulator.can.frame import clear_caches
    from emulator.system import build_system
    from harness.run import RunSpec, configure
    from harness.scenarios.base import Operator

    clear_caches()  # each run pays for its frames, as a fresh run does
    sc, cfg = configure(RunSpec(scenario, seed))
    t0, c0 = time.perf_counter(), time.process_time()
    system = build_system(cfg, seed)
    proc = system.env.process(sc.script(Operator(system)))
    system.env.run(until=proc)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    sim_s = system.env.now / NS_PER_S
    return {"sim_s": sim_s, "wall_s": wall, "cpu_s": cpu,
            "events": _events_scheduled(system.env), "frames": system.bus.frames_ok,
            "periods_ns": design_schedule(cfg, system.bus.frames_ok / sim_s)}


def design_schedule(cfg: Any, frames_per_sim_s: float) -> list[int]:
    """The board instants the design has, as periods (ns): each ACC's servo timer, the SP's
    A/D clock edge and its conversion end, the PC's RT timer and its frame release (all at
    their configured clock periods), and the bus's two instants per frame (arbitration, end
    of frame) at the frame rate the run produced.  Independent of how many SimPy events the
    implementation spends on each instant."""
    periods = [sec.clock.period_ns for sec in cfg.acc]
    periods += [cfg.sp.clock.period_ns] * 2 + [cfg.pc.clock.period_ns] * 2
    if frames_per_sim_s > 0:
        periods.append(int(NS_PER_S / (2.0 * frames_per_sim_s)))
    return periods


def _periodic(env: simpy.Environment, period_ns: int):
    while True:
        yield env.timeout(period_ns)


def run_bare_simpy(sim_s: float, periods_ns: list[int]) -> dict[str, Any]:
    """Bare SimPy: one process per periodic source, nothing else, for `sim_s` seconds."""
    env = simpy.Environment()
    for p in periods_ns:
        env.process(_periodic(env, p))
    t0, c0 = time.perf_counter(), time.process_time()
    env.run(until=int(sim_s * NS_PER_S))
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return {"sim_s": sim_s, "wall_s": wall, "cpu_s": cpu, "events": _events_scheduled(env),
            "processes": len(periods_ns)}


def bench_scenario(scenario: str = "move", repeats: int = 3, seed: int = 0) -> dict[str, Any]:
    """`repeats` pairs (system, then bare SimPy on its design schedule); medians."""
    sys_runs, bare_runs = [], []
    for _ in range(repeats):
        s = run_system(scenario, seed)
        sys_runs.append(s)
        bare_runs.append(run_bare_simpy(s["sim_s"], s["periods_ns"]))
    return scenario_entry(sys_runs, bare_runs)


def _median(runs: list[dict[str, Any]], f) -> float:
    return statistics.median(f(r) for r in runs)


def scenario_entry(sys_runs: list[dict[str, Any]],
                   bare_runs: list[dict[str, Any]]) -> dict[str, float]:
    """One scenario's figures from paired runs: medians of wall/CPU seconds, real-time
    factor and event rates, and the two efficiency ratios (each the median over the pairs,
    so a pair measured under the same load gives one ratio)."""
    pairs = list(zip(sys_runs, bare_runs, strict=True))
    sim_s = sys_runs[-1]["sim_s"]
    return {
        "sim_s": sim_s,
        "wall_s": _median(sys_runs, lambda r: r["wall_s"]),
        "cpu_s": _median(sys_runs, lambda r: r["cpu_s"]),
        "rtf": _median(sys_runs, lambda r: r["sim_s"] / r["wall_s"]),
        "events_per_sim_s": sys_runs[-1]["events"] / sim_s,
        "frames_per_sim_s": sys_runs[-1]["frames"] / sim_s,
        "events_per_s": _median(sys_runs, lambda r: r["events"] / r["wall_s"]),
        "baseline_events_per_s": _median(bare_runs, lambda r: r["events"] / r["wall_s"]),
        "baseline_events_per_sim_s": bare_runs[-1]["events"] / sim_s,
        "baseline_wall_s": _median(bare_runs, lambda r: r["wall_s"]),
        "efficiency": statistics.median(b["wall_s"] / s["wall_s"] for s, b in pairs),
        "efficiency_cpu": statistics.median(b["cpu_s"] / s["cpu_s"] for s, b in pairs),
        "efficiency_events": statistics.median(
            (s["events"] / s["wall_s"]) / (b["events"] / b["wall_s"]) for s, b in pairs),
    }


def run_all(repeats: int = 3, quick: bool = False,
            scenarios: tuple[str, ...] | None = None) -> dict[str, Any]:
    """Every figure, medians over `repeats` (`quick`: one repeat of `move` only unless
    `scenarios` says otherwise, no bus, plant or campaign figures)."""
    from harness.bench_bus import bench_saturated_bus

    repeats = 1 if quick else repeats
    if scenarios is None:
        scenarios = ("move",) if quick else SCENARIOS
    out: dict[str, Any] = {"python": _python(), "compiled_kernel": _kernel()}
    out["scenarios"] = {name: bench_scenario(name, repeats) for name in scenarios}
    out["compiled_modules"] = compiled_modules()
    first = out["scenarios"][scenarios[0]]
    out["system_vs_bare_event_rate"] = first["efficiency_events"]
    if quick:
        return out
    out["bus"] = bench_saturated_bus(n_frames=20000, repeats=repeats)
    from harness.bench_plant import bench_plant

    out["plant"] = bench_plant()
    from harness.campaign.bench import campaign_runs_per_min

    out["campaign_runs_per_min"] = campaign_runs_per_min()
    return out


def _kernel() -> str:
    from plant.joint_step import KERNEL

    return KERNEL


def compiled_modules() -> list[str]:
    """The project's modules this process imported as compiled extensions (mypyc, from a
    wheel build: `pip install .`), sorted; empty for an editable install."""
    roots = ("emulator", "firmware", "plant", "harness")
    return sorted(name for name, mod in list(sys.modules.items())
                  if name.split(".")[0] in roots
                  and str(getattr(mod, "__file__", "") or "").endswith((".so", ".pyd")))


def _python() -> str:
    import platform

    return f"{platform.python_implementation()} {platform.python_version()}"
