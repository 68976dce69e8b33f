"""The Safety Processor's independent monitors on the whole system: no false trip in 60 s of
motion at full load, stuck encoders detected within their window, a stale force block and a
bus-off node ending in a safe state.  Faults go in through the board hooks only."""

from __future__ import annotations

import math

import numpy as np
import pytest

from emulator.can.frame import Frame
from emulator.can.hooks import BitError
from emulator.config import SystemConfig
from emulator.system import build_system
from firmware import canmatrix as cm
from firmware.commands import MoveJoint, SetPauseThreshold
from harness.scenarios.base import Operator
from harness.scenarios.steps import power_up

pytestmark = pytest.mark.slow

Q_A = (0.35, 1.30, 0.40, 0.3, 0.2)
Q_B = (-0.35, 1.90, 0.36, -0.4, -0.2)
SP_TRIPS = {"encoder_mismatch", "ACC1_silent", "ACC2_silent", "ACC3_silent", "ACC1_heartbeat",
            "ACC2_heartbeat", "ACC3_heartbeat", "sync_lost", "pc_watchdog", "force_stop"}


def _do(op: Operator, command, timeout_s: float = 30.0):
    """Type a command and wait until its own verb has finished."""
    op.command(command)
    while True:
        ev = yield from op.wait_event("verb_done", source="PC", timeout_s=timeout_s)
        if ev.details.get("verb") == command.verb:
            return


def _run(script, seed: int = 0, until_s: float = 120.0, cfg: SystemConfig | None = None):
    system = build_system(cfg or SystemConfig(), seed)
    op = Operator(system)
    proc = system.env.process(script(op, system))
    system.env.run(until=proc | system.env.timeout(int(until_s * 1e9)))
    return system


def _wire_diffs(frames: list[tuple[int, bytes]]) -> np.ndarray:
    """Per SYNC: primary (ACCn_POSITION) minus redundant (SP_ENC_A/B, SP_STATUS) per axis."""
    m = {n: cm.message(n) for n in ("SP_ENC_A", "SP_ENC_B", "SP_STATUS", "ACC1_POSITION",
                                    "ACC2_POSITION", "ACC3_POSITION")}
    scale = [cm.KIND_SCALE[cm.AXIS_KIND[a]] for a in cm.AXES[:5]]
    rows, cur = [], None
    for cid, data in frames:
        if cid == cm.SYNC_ID:
            if cur and len(cur["p"]) == 5 and len(cur["r"]) == 5:
                rows.append([(cur["p"][i] - cur["r"][i]) * scale[i] for i in range(5)])
            cur = {"p": {}, "r": {}}
        elif cur is not None:
            for name, msg in m.items():
                if msg.frame_id == cid:
                    raw = msg.codec.unpack(data)
                    if name == "SP_ENC_A":
                        cur["r"].update({0: raw[0], 1: raw[1]})
                    elif name == "SP_ENC_B":
                        cur["r"].update({2: raw[0], 3: raw[1]})
                    elif name == "SP_STATUS":
                        cur["r"][4] = raw[0]
                    else:
                        node = int(name[3])
                        for (a, k), r in zip(cm.ACC_CHANNELS[node], raw, strict=True):
                            if k != "rpm":
                                cur["p"][cm.AXES.index(a)] = r
    return np.array(rows)


def test_no_false_trip_in_60_s_of_full_load_motion() -> None:
    """Full speed and acceleration joint moves with a tool load just below the stop threshold
    (pause check off, as during a recovery): no monitor trips, the relay stays closed."""
    frames: list[tuple[int, bytes]] = []

    def script(op: Operator, system):
        system.bus.add_listener(lambda msg: frames.append((msg.arbitration_id,
                                                            bytes(msg.data)))
                                if not msg.is_error_frame else None)
        yield from power_up(op)
        yield from _do(op, SetPauseThreshold(44.5, check_enabled=False))
        yield op.wait(0.1)  # the SP has read the check off
        system.plant_clock.sync().set_tool_force((0.0, 0.0, -75.0))
        t_end = system.env.now + 60_000_000_000
        k = 0
        while system.env.now < t_end:
            yield from _do(op, MoveJoint(Q_A if k % 2 else Q_B, speed_fraction=1.0))
            k += 1

    system = _run(script, until_s=90.0)
    kinds = {e.kind for e in system.events.events}
    assert not kinds & SP_TRIPS
    assert "fault" not in kinds and "relay_open" not in kinds
    d = _wire_diffs(frames)
    tol = system.cfg.sp.firmware.enc_tolerance
    worst = np.abs(d).max(axis=0)
    assert len(d) > 3000 and all(w < t for w, t in zip(worst, tol, strict=True))
    # the load was really there: the sensed force in the SP's status frames
    st = cm.message("SP_STATUS")
    scale = {s.name: s.scale for s in st.signals}["force_mag"]
    mags = [st.codec.unpack(d_)[st.codec.names.index("force_mag")] * scale
            for cid, d_ in frames if cid == st.frame_id]
    assert max(mags) > 0.8 * system.cfg.sp.firmware.stop_threshold_n


@pytest.mark.parametrize("which", ["redundant", "primary"])
def test_a_stuck_encoder_is_detected_within_its_window(which: str) -> None:
    axis = 0  # theta1, moving
    stuck_at_ns: list[int] = []

    def script(op: Operator, system):
        yield from power_up(op)
        op.command(MoveJoint(Q_A, speed_fraction=0.5))
        yield from op.wait_event("verb_done", timeout_s=30.0)
        op.command(MoveJoint(Q_B, speed_fraction=0.5))
        yield op.wait(1.0)  # cruising
        held: list[int] = []

        def stuck(v: int) -> int:
            if not held:
                held.append(v)
            return held[0]

        stuck_at_ns.append(system.env.now)
        if which == "redundant":
            system.sp.encoder_faults[axis].append(stuck)
        else:
            system.accs[0].encoder_faults[0].append(stuck)
        yield op.wait(2.0)

    system = _run(script)
    t0 = stuck_at_ns[0]
    trip = [e for e in system.events.events if e.source == "SP" and e.kind == "encoder_mismatch"]
    assert trip and trip[0].details["axis"] == "theta1"
    t, q = system.probes.series("truth.q0")
    q_stuck = q[np.searchsorted(t, t0)]
    tol = system.cfg.sp.firmware.enc_tolerance[axis]
    exceed = t[(t > t0) & (np.abs(q - q_stuck) > tol)][0]  # true divergence past the distance
    sync = system.cfg.pc.clock.period_ns
    window = system.cfg.sp.firmware.enc_window_syncs[axis]
    assert exceed <= trip[0].t_ns <= exceed + (window + 1) * sync + 2_000_000
    opened = [e.t_ns for e in system.events.events if e.kind == "relay_open"]
    assert opened and opened[0] > trip[0].t_ns  # and the relay opened: a safe state


def test_a_stale_force_block_stops_the_pc() -> None:
    """The force block's sequence words stop advancing as the PC's port reads them (a DPM
    register fault): the PC sees a stale block and faults with servo off."""
    from firmware import dpm_map as dm

    def script(op: Operator, system):
        yield from power_up(op)
        op.command(MoveJoint(Q_A, speed_fraction=0.5))
        yield op.wait(1.0)
        seq = system.dpm.peek(dm.FORCE_SEQ)[0]

        def freeze(port: str, addr: int, value: int, _t: int) -> int:
            return seq if port == "PC" and addr in (dm.FORCE_SEQ, dm.FORCE_SEQ_END) else value

        system.dpm.faults.append(freeze)
        stuck_ns.append(system.env.now)
        yield op.wait(1.0)

    stuck_ns: list[int] = []
    system = _run(script)
    ev = system.events.events
    fault = [e for e in ev if e.source == "PC" and e.kind == "fault"]
    assert fault and fault[0].details["reason"] == "force_stale"
    period = system.cfg.pc.clock.period_ns
    assert fault[0].t_ns - stuck_ns[0] <= (system.cfg.pc.firmware.stale_ticks_fault + 1) * period
    t, x = system.probes.series("truth.tip_x_m")
    late = t > fault[0].t_ns + 500_000_000
    assert np.ptp(x[late]) < 1e-3  # the arm has stopped


def test_bus_off_of_an_acc_ends_in_a_safe_state() -> None:
    """Every transmission of ACC2 fails on the wire: it goes bus-off; the SP latches it silent
    and opens the relay, the PC loses its heartbeat and faults."""
    failed: list[int] = []

    class Breaker:
        def on_wire(self, tx, frame: Frame, t_ns: int, eof_bits: int):
            if tx.name == "ACC2" and failed:
                return BitError(bit=20)
            return None

    def script(op: Operator, system):
        yield from power_up(op)
        op.command(MoveJoint(Q_A, speed_fraction=0.5))
        yield op.wait(1.0)
        failed.append(system.env.now)
        system.bus.add_hook(Breaker())
        yield op.wait(1.5)

    system = _run(script)
    ev = system.events.events
    kinds = [(e.source, e.kind) for e in ev if e.t_ns > failed[0]]
    assert ("SP", "ACC2_silent") in kinds
    assert ("relay", "relay_open") in kinds
    assert ("PC", "fault") in kinds
    t_open = next(e.t_ns for e in ev if e.kind == "relay_open" and e.t_ns > failed[0])
    assert t_open - failed[0] < 200_000_000
    assert math.isfinite(t_open)
