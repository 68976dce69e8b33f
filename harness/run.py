"""One run: build the system from configuration, drive it with a scenario, write the results.

A run's directory holds `summary.json`, the CAN trace (`trace.log`, candump -L, unless another
format is asked for), `timeseries.csv` and, with `plot=True`, PNG figures.  The summary is
written even when the emulator itself fails (`outcome = harness_error`), so nothing is lost.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
import time
import traceback
from collections.abc import Generator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import simpy

from emulator.clock import NS_PER_S, ns
from emulator.config import SystemConfig
from emulator.system import System, build_system
from harness.config import apply_overrides
from harness.errors import UsageError
from harness.faults.inject import Injector
from harness.faults.spec import FaultSpec, parse_spec
from harness.latency import SetpointTap, latency_metrics
from harness.oracles import OracleTap, classify
from harness.run_end import end_after_stop
from harness.scenarios import get as get_scenario
from harness.scenarios.base import Operator, Scenario, ScenarioTimeout
from harness.scenarios.steps import StepFailed


@dataclass(frozen=True)
class RunSpec:
    """Everything that determines a run (and so its trace bytes)."""

    scenario: str
    seed: int = 0
    overrides: tuple[tuple[str, Any], ...] = ()
    faults: tuple[str, ...] = ()
    max_sim_s: float = 600.0


@dataclass(frozen=True)
class RunResult:
    """What a run produced; `summary()` is the content of summary.json."""

    spec: RunSpec
    outcome: str
    sim_time_s: float
    wall_time_s: float
    events: tuple[dict[str, Any], ...]
    metrics: dict[str, Any]
    error: str | None = None
    files: dict[str, str] = field(default_factory=dict)
    faults: tuple[dict[str, Any], ...] = ()  # per fault: spec, instants injected/detected
    traceback: str | None = None

    def summary(self) -> dict[str, Any]:
        out = {
            "scenario": self.spec.scenario,
            "seed": self.spec.seed,
            "faults": list(self.faults),
            "overrides": {k: v for k, v in self.spec.overrides},
            "sim_time_s": self.sim_time_s,
            "wall_time_s": self.wall_time_s,
            "real_time_factor": (self.sim_time_s / self.wall_time_s
                                 if self.wall_time_s > 0 else None),
            "outcome": self.outcome,
            "events": list(self.events),
            "metrics": self.metrics,
            "files": self.files,
        }
        if self.error:
            out["error"] = self.error
        if self.traceback:
            out["traceback"] = self.traceback
        return out


SCENARIO_PREFIX = "scenario."


def split_overrides(overrides: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """(system overrides, `scenario.*` overrides) of one run."""
    scen = {k: v for k, v in overrides.items() if k.startswith(SCENARIO_PREFIX)}
    return {k: v for k, v in overrides.items() if k not in scen}, scen


def scenario_params(cls: type[Scenario], overrides: dict[str, Any]) -> Any:
    """The scenario's `Params` with `scenario.KEY` overrides applied (errors name the key)."""
    root = dataclasses.make_dataclass("ScenarioRoot", [("scenario", cls.Params)], frozen=True)
    return apply_overrides(root(cls.Params()), overrides).scenario


PROBE_SPOOL = ".probes"  # in the output directory while a run lasts
PROBE_FLUSH_NS = 10 * NS_PER_S
# A paced run flushes in small pieces: a flush is one event that stops the pacer for its
# whole wall time (10 s of samples: ~40-100 ms, longer than an RT period; 1 s: ~1-4 ms).
LIVE_PROBE_FLUSH_NS = NS_PER_S


def stream_probes(system: System, spool: Path, every_ns: int = PROBE_FLUSH_NS) -> None:
    """Move the probes' samples to `spool` every `every_ns` of simulated time, so that memory
    stays flat however long the run (the trace writers stream already)."""
    system.probes.spool_to(spool)
    env = system.env

    def flusher() -> Generator[simpy.Event, None, None]:
        while True:
            yield env.timeout(every_ns)
            system.probes.flush(env._now)

    env.process(flusher())


def configure(spec: RunSpec) -> tuple[Scenario, SystemConfig]:
    """The scenario object and the validated configuration tree of a run."""
    system_over, scen_over = split_overrides(dict(spec.overrides))
    cls = get_scenario(spec.scenario)
    scenario = cls(scenario_params(cls, scen_over))
    cfg = scenario.configure(SystemConfig())
    cfg = apply_overrides(cfg, system_over)
    try:
        scenario.check(cfg)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    check_faults(scenario, spec)
    return scenario, cfg


def check_faults(scenario: Scenario, spec: RunSpec,
                 where: str = "--fault") -> tuple[FaultSpec, ...]:
    """Parse the run's fault specs and check their triggers against the scenario: a phase it
    never marks, or an instant after its end, is a UsageError naming the fault."""
    out = []
    end_s = min(spec.max_sim_s, scenario.duration_s or spec.max_sim_s)
    for text in spec.faults:
        fs = parse_spec(text, where)
        trig = fs.trigger
        if trig.phase is not None and scenario.phases and trig.phase not in scenario.phases:
            raise UsageError(f"{where} {text!r}: scenario {scenario.name} has no phase "
                             f"{trig.phase!r} (phases: {', '.join(scenario.phases)})")
        if trig.at_s is not None and trig.at_s >= end_s:
            raise UsageError(f"{where} {text!r}: trigger t={trig.at_s:g} s is after the end of "
                             f"scenario {scenario.name} ({end_s:g} s)")
        out.append(fs)
    return tuple(out)


def execute(spec: RunSpec, out_dir: Path | None = None, trace_formats: tuple[str, ...] = (),
            plot: bool = False, timeseries: bool = True, live: Any = None,
            progress: bool = False) -> RunResult:
    """Run `spec`; with `out_dir`, write the run's files there: always `trace.log`
    (candump -L) and summary.json, the trace again in each of `trace_formats` (e.g. "pcap"),
    and timeseries.csv unless `timeseries` is False (campaign runs).  ``live``
    (`harness.live.LiveOptions`) paces the run, bridges it and streams candump lines; its
    figures go to summary.json as ``live``.  With `progress`, a progress bar of simulated
    time and the scenario phase on stderr (a terminal only)."""
    scenario, cfg = configure(spec)
    fault_specs = check_faults(scenario, spec)
    files: dict[str, str] = {}
    writers = []
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
        from harness.tracewriter import TraceWriter  # python-can writers are chosen by suffix

        for fmt in dict.fromkeys(("log", *trace_formats)):
            name = f"trace.{fmt}"
            writers.append(TraceWriter(out_dir / name))
            files["trace" if fmt == "log" else f"trace_{fmt}"] = name
    wall0 = time.perf_counter()
    system: System | None = None
    error = None
    tap = OracleTap()
    setpoints = SetpointTap(cfg.bus.epoch_ns)  # set-points on the wire, per RT tick
    finished = True
    stalled: str | None = None
    injector: Injector | None = None
    session = None
    try:
        system = build_system(cfg, spec.seed)
        if out_dir is not None:
            stream_probes(system, out_dir / PROBE_SPOOL,
                          PROBE_FLUSH_NS if live is None else LIVE_PROBE_FLUSH_NS)
        for writer in writers:
            system.bus.add_listener(writer)
        system.bus.add_listener(tap)
        system.bus.add_listener(setpoints)
        if live is not None:
            import sys

            from harness.live import LiveSession

            session = LiveSession(system, live, sys.stdout)
        op = Operator(system)
        injector = Injector(system, fault_specs)
        proc = system.env.process(scenario.script(op))
        ended = end_after_stop(system, scenario.observe_after_stop_s)
        try:
            timeout = system.env.timeout(ns(spec.max_sim_s))
            if session is not None:
                session.run(proc | timeout | ended)
            else:
                _run(system, [proc, timeout, ended], progress)
        except (ScenarioTimeout, StepFailed) as exc:
            # The robot did not do what the script waited for: judge it, it is no crash.
            finished, stalled = False, str(exc)
        else:
            if session is not None and session.stopped_by:
                error = f"run stopped early: {session.stopped_by}"
            elif ended.triggered and not proc.triggered:
                finished, stalled = False, ended.value
            elif not proc.triggered:
                # A time budget ran out: that says nothing about safety, so no oracle verdict.
                error = (f"scenario did not finish within max_sim_s = {spec.max_sim_s} s of "
                         "simulated time")
    except UsageError:
        raise
    except Exception as exc:  # the emulator failed: keep what we have, say so
        error = "".join(traceback.format_exception_only(type(exc), exc)).strip()
        error_tb = traceback.format_exc()
    else:
        error_tb = None
    finally:
        if session is not None:
            session.close()
        for writer in writers:
            writer.close()
    wall = time.perf_counter() - wall0
    sim_s = system.env.now / NS_PER_S if system is not None else 0.0
    metrics: dict[str, Any] = {}
    events: tuple[dict[str, Any], ...] = ()
    outcome = "harness_error"
    if system is not None:
        events = tuple(e.as_json() for e in system.events.events)
        if error is None:
            try:
                metrics = scenario.metrics(system) if finished else {}
                metrics.update(latency_metrics(system, setpoints))
                if stalled:
                    metrics["scenario_stalled"] = stalled
                overcut = scenario.overcut_mm(system)
                if overcut is not None:
                    metrics["overcut_mm"] = overcut
                undercut = scenario.undercut_mm(system)
                if undercut is not None:
                    metrics["undercut_mm"] = undercut
                outcome = classify(system, tap, metrics, scenario_finished=finished,
                                   overcut_mm=overcut, undercut_mm=undercut)
            except Exception as exc:
                error = "".join(traceback.format_exception_only(type(exc), exc)).strip()
                error_tb = traceback.format_exc()
        if out_dir is not None and timeseries:
            from harness.timeseries import write_timeseries

            files["timeseries"] = write_timeseries(system, out_dir)
            files.update(scenario.write_files(system, out_dir))
            if plot:
                from harness.plots import plot_run

                files.update(plot_run(system, out_dir))
                files.update(scenario.plots(system, out_dir))
        if out_dir is not None:
            system.probes.close()
            shutil.rmtree(out_dir / PROBE_SPOOL, ignore_errors=True)
    records = tuple(r.as_json() for r in injector.records) if injector else ()
    result = RunResult(spec, outcome, sim_s, wall, events, metrics, error, files, records,
                       error_tb)
    if out_dir is not None:
        summary = result.summary()
        if session is not None:
            summary["live"] = session.summary()
        (out_dir / "summary.json").write_text(json.dumps(summary, indent=2, default=_json) + "\n")
    return result


PROGRESS_STEP_NS = 500_000_000  # progress bar refresh: every 0.5 s of simulated time


def _run(system: System, ends: list[simpy.Event], progress: bool) -> None:
    """Run until the first of `ends`; with `progress`, in steps of simulated time that update
    a progress bar.  Stopping after a step's timeout and going on processes the other events
    in the same order, and the run ends when one of `ends` does, so the trace is the same as
    without the bar.  (The stop condition is built from `ends` each step: SimPy flattens a
    condition of conditions, so a nested one would never count as processed.)"""
    env = system.env
    if not progress:
        env.run(until=env.any_of(ends))
        return
    from tqdm import tqdm

    with tqdm(unit=" sim s", bar_format="{desc} {n:.1f}{unit} [{elapsed}, {rate_fmt}]",
              disable=None, leave=False) as bar:
        while not any(e.processed for e in ends):
            t0 = env.now
            env.run(until=env.any_of([*ends, env.timeout(PROGRESS_STEP_NS)]))
            phases = [e for e in system.events.events[-200:] if e.kind == "phase"]
            if phases:
                bar.set_description_str(f"phase {phases[-1].details.get('name', '')}",
                                        refresh=False)
            bar.update((env.now - t0) / NS_PER_S)


def _json(o: Any) -> Any:
    if hasattr(o, "tolist"):
        return o.tolist()
    if isinstance(o, (set, tuple)):
        return list(o)
    return str(o)
