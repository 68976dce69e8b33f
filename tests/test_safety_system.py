"""Safety end to end on the whole emulated system, judged by the plant's truth and the wires:
the obstacle scenario's recovery kinds, the stop path with the relay and the button, the pause
and stop latencies against their bounds."""

from __future__ import annotations

import math

import numpy as np
import pytest

from emulator.config import SystemConfig
from emulator.system import build_system
from harness.latency import SetpointTap, latency_metrics, upward_crossings
from harness.oracles import power_without_operator
from harness.run import RunSpec, execute
from harness.scenarios.base import Operator
from harness.scenarios.obstacle import ObstacleParams, ObstacleScenario

pytestmark = pytest.mark.slow


def _force_bound_ms(cfg: SystemConfig) -> tuple[float, float]:
    """(pause, stop) latency bounds (ms) from the configuration: a crossing just after an A/D
    sample waits one A/D period, then the conversion; a pause then waits for the PC's next
    tick (one RT period, its interrupt latency and compute time before the set-points leave,
    about 0.5 ms of frames); a stop waits for the relay's contacts.  Plus one truth-probe
    period for the interpolated crossing instant."""
    ad = cfg.sp.clock.period_ns / 1e6 + cfg.sp.adc.conversion_ns / 1e6
    probe = cfg.acc[0].clock.period_ns / 1e6
    rt = cfg.pc.rt
    pause = (ad + cfg.pc.clock.period_ns / 1e6 + (rt.latency_min_ns + 6 * rt.latency_std_ns
                                                  + rt.compute_ns) / 1e6 + 0.5 + probe)
    stop = ad + cfg.relay.open_delay_ns / 1e6 + probe
    return pause, stop


@pytest.mark.parametrize("kind", [1, 2, 3])
def test_each_recovery_kind_ends_where_the_paper_says(kind: int) -> None:
    res = execute(RunSpec("obstacle", seed=kind, overrides=(("scenario.recovery", kind),)))
    m = res.metrics
    assert res.outcome == "paused_recovered", m
    assert m["end_error_mm"] < 0.5  # at the destination of the interrupted line
    if kind in (1, 2):  # back through the interruption point (within the servo's error
        # under the ~50 N load there: the true rigid tip vs the measured, nominal pose)
        assert m["closest_to_interruption_after_recover_mm"] < 1.0
    else:  # straight on to the destination from where the operator left it
        assert m["closest_to_interruption_after_recover_mm"] > 20.0
    kinds = [e["kind"] for e in res.events]
    assert kinds.index("pause") < kinds.index("backoff_done") < kinds.index("recovery_done")
    pause_bound, _ = _force_bound_ms(SystemConfig())
    assert 0.0 < m["pause_latency_ms"] <= pause_bound


def _rigid_run(seed: int = 0):
    """The rigid obstacle, with the A/D counts and the relay permit line recorded."""
    scen = ObstacleScenario(ObstacleParams(rigid=True))
    cfg = scen.configure(SystemConfig())
    system = build_system(cfg, seed)
    samples: list[tuple[int, tuple[int, ...]]] = []
    system.sp.count_faults.append(lambda c: (samples.append((system.env.now, tuple(c))), c)[1])
    permit: list[tuple[int, bool]] = []
    set_permit = system.relay.set_permit

    def spy(on: bool) -> None:
        permit.append((system.env.now, bool(on)))
        set_permit(on)

    system.relay.set_permit = spy
    tap = SetpointTap(cfg.bus.epoch_ns)
    system.bus.add_listener(tap)
    op = Operator(system)
    proc = system.env.process(scen.script(op))
    system.env.run(until=proc | system.env.timeout(60_000_000_000))
    assert proc.triggered
    return system, samples, permit, tap


def test_rigid_obstacle_stop_relay_and_button() -> None:
    system, samples, permit, tap = _rigid_run()
    cfg = system.cfg
    sp = cfg.sp.firmware
    lsb = cfg.sp.adc.range_v / (1 << (cfg.sp.adc.bits - 1))
    gain = [1.0 / v for v in cfg.plant.sensor.volts_per_unit]
    mags = [math.sqrt(sum((c[i] * lsb * gain[i]) ** 2 for i in range(3))) for _, c in samples]
    first = next(i for i, f in enumerate(mags) if f >= sp.stop_threshold_n)
    t_done = samples[first][0] + cfg.sp.adc.conversion_ns
    # the relay driver is released when the conversion of that very sample completes
    t_on = next(t for t, on in permit if on)
    drops = [t for t, on in permit if not on and t > t_on]
    assert drops and drops[0] == t_done
    # latency from the true force crossing to the contacts opening, within its bound
    metrics = latency_metrics(system, tap)
    _, stop_bound = _force_bound_ms(cfg)
    probe_ms = cfg.acc[0].clock.period_ns / 1e6  # the interpolated crossing's uncertainty
    assert cfg.relay.open_delay_ns / 1e6 - probe_ms < metrics["stop_latency_ms"] <= stop_bound
    # the button does nothing while the true force is above the stop threshold ...
    t, f = system.probes.series("truth.force_n")
    ev = system.events.events
    presses = [e for e in ev if e.source == "relay" and e.kind == "button"]
    ons = [e.t_ns for e in ev if e.source == "relay" and e.kind == "power_on"]
    opened = next(e.t_ns for e in ev if e.source == "relay" and e.kind == "relay_open")
    refused = [p for p in presses if p.t_ns > opened and not p.details["permit"]]
    assert refused
    for p in refused:
        assert f[np.searchsorted(t, p.t_ns) - 1] >= sp.stop_threshold_n
        assert not any(p.t_ns <= x <= p.t_ns + cfg.relay.close_delay_ns for x in ons)
    # ... power came back only through a later press, with the force below the threshold
    again = [x for x in ons if x > opened]
    assert again
    press = max(p.t_ns for p in presses if p.t_ns <= again[0])
    assert f[np.searchsorted(t, press) - 1] < sp.stop_threshold_n
    assert power_without_operator(system) is None  # never by the PC


def test_pause_latency_is_measured_from_truth_and_the_wire() -> None:
    """An independent recomputation: the frozen tick found here by comparing the decoded
    set-point values (not the frame bytes) gives the same latency as the harness."""
    res_sys = ObstacleScenario(ObstacleParams(recovery=1))
    cfg = res_sys.configure(SystemConfig())
    system = build_system(cfg, 7)
    tap = SetpointTap(cfg.bus.epoch_ns)
    system.bus.add_listener(tap)
    samples: list[tuple[int, tuple[int, ...]]] = []
    system.sp.count_faults.append(lambda c: (samples.append((system.env.now, tuple(c))), c)[1])
    frames: list[tuple[int, int, bytes]] = []
    system.bus.add_listener(lambda m: frames.append(
        (m.timestamp_ns - cfg.bus.epoch_ns, m.arbitration_id, bytes(m.data)))
        if not m.is_error_frame else None)
    op = Operator(system)
    proc = system.env.process(res_sys.script(op))
    system.env.run(until=proc | system.env.timeout(60_000_000_000))
    got = latency_metrics(system, tap)["pause_latency_ms"]
    t, f = system.probes.series("truth.force_n")
    tc = upward_crossings(t, f, cfg.pc.firmware.pause_threshold_n)[0]
    from firmware import canmatrix as cm

    codecs = {cm.message(f"ACC{n}_SETPOINT").frame_id: cm.message(f"ACC{n}_SETPOINT").codec
              for n in (1, 2, 3)}
    ticks: list[list] = []
    for ts, cid, data in frames:
        if cid == cm.SYNC_ID:
            ticks.append([ts, None, {}])
        elif cid in codecs and ticks:
            ticks[-1][1] = ts
            ticks[-1][2][cid] = codecs[cid].unpack(data)
    k = next(j for j in range(1, len(ticks)) if ticks[j][0] > tc
             and ticks[j][2] == ticks[j - 1][2])
    assert got == pytest.approx((ticks[k][1] - tc) / 1e6, abs=1e-9)
    # ... and that tick is the first RT tick after the SP's first A/D sample above the
    # threshold (the PC's DPM read follows its SYNC by well under 1 ms)
    lsb = cfg.sp.adc.range_v / (1 << (cfg.sp.adc.bits - 1))
    gain = [1.0 / v for v in cfg.plant.sensor.volts_per_unit]
    first = next(ts for ts, c in samples if ts > tc - 5_000_000 and math.sqrt(
        sum((c[i] * lsb * gain[i]) ** 2 for i in range(3))) > cfg.pc.firmware.pause_threshold_n)
    done = first + cfg.sp.adc.conversion_ns
    assert ticks[k - 1][0] - 1_000_000 < done < ticks[k][0]
