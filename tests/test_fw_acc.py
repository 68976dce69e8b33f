"""ACC servo on a rigid-inertia fake plant written here (independent of plant/)."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest
from fakehal import FakeBoardHal

from firmware import canmatrix as cm
from firmware.acc import (
    EMCY_FOLLOWING_ERROR,
    EMCY_OVERSPEED,
    EMCY_POSITION_LIMIT,
    FAULT_FOLLOWING,
    AccChannelConfig,
    AccConfig,
    AccFirmware,
)
from firmware.canopen import nmt_frame

CPU = 4 * 2000 * 100 / (2 * math.pi)
T_PC = 18_200_000


def wrap32(v: int) -> int:
    return ((v + 0x8000_0000) & 0xFFFF_FFFF) - 0x8000_0000


class Sim(FakeBoardHal):
    """ACC1 (two rotary joints) on J q'' = Kt V - load, with the PC's SYNC/set-point timing."""

    def __init__(self, q0=(0.0, 0.0), enc_offset=0, J=(3.0, 1.0), kt=(20.0, 10.0),
                 limit: float = 3.0, cpu: float = CPU) -> None:
        super().__init__()
        self.cpu = cpu
        self.q = list(q0)
        self.v = [0.0, 0.0]
        self.volts = [0.0, 0.0]
        self.amp = [False, False]
        self.power = True
        self.blocked = [False, False]
        self.J, self.kt = J, kt
        self.enc_offset = enc_offset
        self.dac_writes: list[tuple[int, int]] = []
        chans = tuple(AccChannelConfig(n, "rot", cpu, kt[i], J[i], limit_min=-limit,
                                       limit_max=limit, ferr_limit=0.01, v_max=2.0)
                      for i, n in enumerate(("theta1", "theta2")))
        self.fw = AccFirmware(AccConfig(1, channels=chans), self)

    timestamp_sends = True

    # AccHal
    def read_encoder(self, ch: int) -> int:
        return wrap32(round(self.q[ch] * self.cpu) + self.enc_offset)

    def write_dac(self, ch: int, counts: int) -> None:
        assert -32768 <= counts <= 32767
        self.volts[ch] = counts * 10.0 / 32767
        self.dac_writes.append((ch, counts))

    def set_amp_enable(self, ch: int, on: bool) -> None:
        self.amp[ch] = on

    def power_ok(self) -> bool:
        return self.power

    # driving
    def frame(self, name: str, *raw: int) -> None:
        m = cm.message(name)
        self.fw.on_frame(m.frame_id, m.codec.pack(*raw))

    def boot(self) -> None:
        self.fw.on_reset()
        self.fw.on_frame(0, nmt_frame(cm.NMT_START, 0))
        self.frame("ACC1_CONTROL", 1, 1, 0, 1)

    def run(self, until_ns: int, setpoint=None, dt_ns: int = 100_000) -> list[tuple]:
        """Advance; setpoint(t_s) -> (q0, q1) is the PC's plan, sent for the next SYNC."""
        log = []
        while self.t < until_ns:
            self.t += dt_ns
            for i in range(2):
                self.motor_step(i, dt_ns)
            if (self.t - 300_000) % 1_000_000 == 0:  # servo tick, phase 0.3 ms
                self.fw.on_tick()
            if self.sync_due():
                self.fw.on_frame(cm.SYNC_ID, bytes([1]))
                log.append((self.t, tuple(self.q)))
            if setpoint is not None and self.t % T_PC == 1_500_000:
                k = self.t // T_PC
                q0, q1 = setpoint((k + 1) * T_PC * 1e-9)
                self.frame("ACC1_SETPOINT", round(q0 / 1e-6), round(q1 / 1e-6))
        return log

    def sync_due(self) -> bool:
        """True when the PC's SYNC arrives now (on time: at every multiple of T_PC)."""
        return self.t % T_PC == 0

    def motor_step(self, i: int, dt_ns: int) -> None:
        """Motor i over dt_ns: explicit Euler without friction (a blocked motor is held)."""
        if self.blocked[i]:
            self.v[i] = 0.0
            return
        u = self.kt[i] * self.volts[i] if (self.amp[i] and self.power) else 0.0
        self.v[i] += u / self.J[i] * dt_ns * 1e-9
        self.q[i] += self.v[i] * dt_ns * 1e-9


def test_tracks_ramp() -> None:
    sim = Sim()
    sim.boot()

    def ramp(t: float) -> tuple[float, float]:
        return (max(0.0, t - 0.2) * 0.3, -max(0.0, t - 0.2) * 0.2)

    log = sim.run(2_000_000_000, ramp)
    errs = [abs(q[0] - ramp(t * 1e-9)[0]) + abs(q[1] - ramp(t * 1e-9)[1])
            for t, q in log if t > 600_000_000]
    assert max(errs) < 2e-4  # rad, i.e. < 0.1 mm at 0.5 m radius
    assert sim.fw.ch[0].faults == 0


def _ferr_at_sync(sim: Sim, t: int) -> tuple[float, float]:
    """SYNC at board time t (no servo tick in between): TPDO2 following errors [rad]."""
    sim.t = t
    sim.fw.on_frame(cm.SYNC_ID, b"\x01")
    st = [d for _, i, d in sim.sent if i == 0x281][-1]
    vals = cm.message("ACC1_STATUS").codec.unpack(st)
    return vals[9] * 1e-6, vals[10] * 1e-6


def test_interpolation_reaches_setpoint_at_next_sync() -> None:
    # Both axes blocked at 0: the following error at a SYNC is the reference there, as the
    # servo interrupt (on_tick) uses it.  Independent expectation: the straight line from the
    # reference at arrival to the set-point at t(SYNC) + T_pc, held extrapolate_max_ns later.
    sim = Sim()
    sim.boot()
    sim.blocked = [True, True]
    sim.run(T_PC * 6)
    t_sync = sim.fw.t_sync_ns
    assert t_sync == T_PC * 6
    p_start = 0.0  # enabled at 0, no set-point yet: the reference holds there
    sim.t = t_sync + 1_500_000
    sim.frame("ACC1_SETPOINT", 5_000, -3_000)  # 5 mrad, -3 mrad for the next SYNC
    t_a = sim.t
    for frac in (0.25, 0.5, 1.0):
        t = round(t_a + frac * (t_sync + T_PC - t_a))
        sim.run((t - 1) // 100_000 * 100_000)  # servo ticks before t
        e0, e1 = _ferr_at_sync(sim, t)
        assert e0 == pytest.approx(p_start + frac * (0.005 - p_start), abs=2e-6)
        assert e1 == pytest.approx(frac * -0.003, abs=2e-6)
    # late next set-point: keeps the slope for extrapolate_max_ns, then holds
    slope = 0.005 / ((t_sync + T_PC - t_a) * 1e-9)
    late = t_sync + T_PC + sim.fw.cfg.extrapolate_max_ns
    e_hold = 0.005 + slope * sim.fw.cfg.extrapolate_max_ns * 1e-9
    for t in (late, late + 5_000_000):
        assert _ferr_at_sync(sim, t)[0] == pytest.approx(e_hold, abs=2e-6)


def test_first_enable_starts_from_current_position() -> None:
    sim = Sim(q0=(0.5, -0.7))
    sim.fw.on_reset()
    sim.fw.on_frame(0, nmt_frame(cm.NMT_START, 0))
    sim.run(5_000_000)
    sim.frame("ACC1_CONTROL", 1, 1, 0, 1)
    sim.run(200_000_000)
    assert sim.q[0] == pytest.approx(0.5, abs=1e-5)
    assert sim.q[1] == pytest.approx(-0.7, abs=1e-5)
    assert all(abs(c) < 500 for _, c in sim.dac_writes)


def test_following_error_latches_and_emcy_once() -> None:
    sim = Sim()
    sim.boot()
    sim.blocked[0] = True
    log = sim.run(1_000_000_000, lambda t: (t * 0.3, 0.0))
    assert log
    c0 = sim.fw.ch[0]
    assert c0.faults & FAULT_FOLLOWING and not c0.active
    assert sim.amp[0] is False and sim.volts[0] == 0.0
    emcy = [d for _, i, d in sim.sent if i == 0x81]
    assert len(emcy) == 1
    code, _reg, axis, detail = cm.message("ACC1_EMCY").codec.unpack(emcy[0])
    assert (code, axis) == (EMCY_FOLLOWING_ERROR, 0) and detail * 1e-6 > 0.01
    # status PDO shows it; the other channel keeps running
    st = [d for _, i, d in sim.sent if i == 0x281][-1]
    vals = cm.message("ACC1_STATUS").codec.unpack(st)
    assert vals[0] == 0 and vals[1] == 1 and vals[4] == 1
    # fault reset (rising edge) clears it and sends the EMCY "no error"
    sim.blocked[0] = False
    sim.frame("ACC1_CONTROL", 1, 1, 1, 2)
    assert c0.faults == 0
    last = [d for _, i, d in sim.sent if i == 0x81][-1]
    assert cm.message("ACC1_EMCY").codec.unpack(last)[0] == 0


def test_no_torque_without_power_and_no_windup() -> None:
    sim = Sim()
    sim.boot()
    sim.run(100_000_000)
    sim.power = False
    sim.q[0] = 0.05  # axis moved while unpowered (pushed by hand)
    n = len(sim.dac_writes)
    sim.run(300_000_000, lambda t: (0.0, 0.0))
    assert all(c == 0 for _, c in sim.dac_writes[n:])
    assert sim.amp == [False, False]
    assert sim.fw.ch[0].integ == 0.0
    sim.power = True
    sim.run(301_000_000)
    # restarts from where the axis is: no jump back to the old set-point
    assert _ferr_at_sync(sim, sim.t)[0] == pytest.approx(0.0, abs=1e-5)
    assert sim.q[0] == pytest.approx(0.05, abs=1e-5)
    assert sim.fw.ch[0].faults == 0


def test_encoder_wrap() -> None:
    # 2**31 counts per rad: the signed 32-bit counter wraps at q = 1 rad.
    sim = Sim(q0=(0.99, 0.0), cpu=2.0**31)
    sim.boot()
    sim.run(1_000_000_000, lambda t: (0.99 + max(0.0, t - 0.1) * 0.05, 0.0))
    assert sim.q[0] > 1.02 and sim.read_encoder(0) < 0  # the counter wrapped
    assert sim.fw.ch[0].faults == 0
    assert sim.fw.ch[0].pos == pytest.approx(sim.q[0], abs=1e-4)


def test_pdos_only_when_operational() -> None:
    sim = Sim()
    sim.fw.on_reset()
    sim.fw.on_frame(cm.SYNC_ID, b"\x01")
    assert [i for _, i, _ in sim.sent] == [0x701]
    sim.fw.on_frame(0, nmt_frame(cm.NMT_START, 1))
    sim.q = [0.25, -0.125]
    sim.fw.on_frame(cm.SYNC_ID, b"\x02")
    ids = [i for _, i, _ in sim.sent]
    assert ids[-2:] == [0x181, 0x281]
    pos = cm.message("ACC1_POSITION").codec.unpack(sim.sent[-2][2])
    assert pos == pytest.approx((250_000, -125_000), abs=10)  # one count is 7.9 urad


class RampHal(FakeBoardHal):
    """An ACC1 whose axes are driven from outside at constant speed (the DAC moves nothing):
    encoder counts = counts_per_ms * t exactly, so the servo's velocity estimate must settle
    to that speed and stay there."""

    timestamp_sends = True

    def __init__(self, counts_per_ms=(3, -2)) -> None:
        super().__init__()
        self.cpms = counts_per_ms
        self.dac: list[tuple[int, int, int]] = []

    def read_encoder(self, ch: int) -> int:
        return wrap32(self.cpms[ch] * self.t // 1_000_000)

    def write_dac(self, ch: int, counts: int) -> None:
        self.dac.append((self.t, ch, counts))

    def set_amp_enable(self, ch: int, on: bool) -> None:
        pass

    def power_ok(self) -> bool:
        return True


def _ramp_run(sync_times: list[int]) -> RampHal:
    hal = RampHal()
    # Large limits: nothing trips, only the control law shows in the DAC.
    chans = tuple(AccChannelConfig(n, "rot", CPU, 20.0, 3.0, ferr_limit=1.0, v_max=100.0)
                  for n in ("theta1", "theta2"))
    fw = AccFirmware(AccConfig(1, channels=chans), hal)
    fw.on_reset()
    fw.on_frame(0, nmt_frame(cm.NMT_START, 0))
    m = cm.message("ACC1_CONTROL")
    fw.on_frame(m.frame_id, m.codec.pack(1, 1, 0, 1))
    syncs = sorted(sync_times)
    for k in range(1, 120):
        t_tick = k * 1_000_000
        while syncs and syncs[0] < t_tick:
            hal.t = syncs.pop(0)
            fw.on_frame(cm.SYNC_ID, b"\x01")
        hal.t = t_tick
        fw.on_tick()
    return hal


def test_sync_between_servo_ticks_does_not_disturb_the_velocity_estimate() -> None:
    # SYNCs at arbitrary phases between servo ticks (a real ACC latches its counter in
    # hardware at SYNC).  The servo's velocity estimate feeds Kd (vref - v) into the DAC:
    # the DAC sequence must be exactly the one of the same run without any SYNC.
    sync_times = [round(18_200_000 * k + 1e6 * f)
                  for k, f in zip(range(1, 7), (0.13, 0.5, 0.77, 0.01, 0.99, 0.31), strict=True)]
    quiet = _ramp_run([])
    synced = _ramp_run(sync_times)
    assert len(quiet.dac) > 150
    assert [(t, ch, c) for t, ch, c in synced.dac] == quiet.dac
    # TPDO1 carries the counter latched at the SYNC instant (one count: 7.9 urad).
    pos = [(t, cm.message("ACC1_POSITION").codec.unpack(d))
           for t, i, d in synced.sent if i == 0x181]
    assert [t for t, _ in pos] == sync_times
    for t, (p0, p1) in pos:
        assert p0 * 1e-6 == pytest.approx((3 * t // 1_000_000) / CPU, abs=1e-6)
        assert p1 * 1e-6 == pytest.approx((-2 * t // 1_000_000) / CPU, abs=1e-6)


class SpindleHal(RampHal):
    def __init__(self) -> None:
        super().__init__((0, 0))
        self.power = True

    def power_ok(self) -> bool:
        return self.power


def test_spindle_position_signal_is_the_commanded_rpm() -> None:
    # ACC3: pitch + spindle (no tachometer: counts_per_unit 0, 3000 rpm per volt).
    hal = SpindleHal()
    fw = AccFirmware(AccConfig(3), hal)
    fw.on_reset()
    fw.on_frame(0, nmt_frame(cm.NMT_START, 0))
    sp, ctl = cm.message("ACC3_SETPOINT"), cm.message("ACC3_POSITION")

    def spindle_at_sync(enable: int, rpm: int) -> int:
        m = cm.message("ACC3_CONTROL")
        fw.on_frame(m.frame_id, m.codec.pack(1, enable, 0, 1))
        fw.on_frame(sp.frame_id, sp.codec.pack(0, rpm))
        hal.t += 1_000_000
        fw.on_tick()
        hal.t += 400_000
        fw.on_frame(cm.SYNC_ID, b"\x01")
        return ctl.codec.unpack([d for _, i, d in hal.sent if i == ctl.frame_id][-1])[1]

    assert spindle_at_sync(1, 1500) == 1500
    assert spindle_at_sync(1, -2400) == -2400
    assert spindle_at_sync(1, 40_000) == 30_000  # saturated at 10 V * 3000 rpm/V
    assert spindle_at_sync(0, 1500) == 0  # disabled: nothing commanded
    hal.power = False
    assert spindle_at_sync(1, 1500) == 0  # unpowered: the channel is not active


class DrivenHal(RampHal):
    """An ACC1 whose theta1 encoder follows `counts(t)` whatever the DAC says (an external
    force, or a runaway amplifier); records the amplifier enables and the last DAC counts."""

    def __init__(self, counts) -> None:
        super().__init__((0, 0))
        self.counts = counts
        self.amp = [False, False]

    def read_encoder(self, ch: int) -> int:
        return wrap32(self.counts(self.t)) if ch == 0 else 0

    def set_amp_enable(self, ch: int, on: bool) -> None:
        self.amp[ch] = on

    def last_dac(self, ch: int) -> int:
        return [c for _, i, c in self.dac if i == ch][-1]


def _driven_acc(hal: DrivenHal, theta1: AccChannelConfig) -> AccFirmware:
    theta2 = AccChannelConfig("theta2", "rot", CPU, 20.0, 3.0, ferr_limit=1.0, v_max=100.0)
    fw = AccFirmware(AccConfig(1, channels=(theta1, theta2)), hal)
    fw.on_reset()
    fw.on_frame(0, nmt_frame(cm.NMT_START, 0))
    m = cm.message("ACC1_CONTROL")
    fw.on_frame(m.frame_id, m.codec.pack(1, 1, 0, 1))
    return fw


def _status_at_sync(hal: DrivenHal, fw: AccFirmware) -> dict[str, int]:
    fw.on_frame(cm.SYNC_ID, b"\x01")
    st = cm.message("ACC1_STATUS")
    data = [d for _, i, d in hal.sent if i == st.frame_id][-1]
    return dict(zip(st.codec.names, st.codec.unpack(data), strict=True))


def _emcys(hal: DrivenHal) -> list[tuple[int, ...]]:
    m = cm.message("ACC1_EMCY")
    return [m.codec.unpack(d) for _, i, d in hal.sent if i == m.frame_id]


def _run_ticks(hal: DrivenHal, fw: AccFirmware, until_ms: int, stop=None) -> int:
    """Servo ticks at 1, 2, ... ms up to until_ms (or the first tick where stop() holds)."""
    k = hal.t // 1_000_000
    while k < until_ms:
        k += 1
        hal.t = k * 1_000_000
        fw.on_tick()
        if stop is not None and stop():
            break
    return k


_POS_SCALE = {s.name: s.scale for s in cm.message("ACC1_POSITION").signals}["theta1_pos"]


def test_joint_limit_latches_one_emcy_and_disables() -> None:
    # theta1 pushed from outside at 3 counts/ms past limit_max (the reference holds at 0; the
    # following-error limit is wide, so only the joint limit can trip).
    limit_max, start_ms, cpms = 0.005, 20, 3
    theta1 = AccChannelConfig("theta1", "rot", CPU, 20.0, 3.0, limit_min=-0.005,
                              limit_max=limit_max, ferr_limit=1.0, v_max=1.0)
    hal = DrivenHal(lambda t: cpms * max(0, t - start_ms * 1_000_000) // 1_000_000)
    fw = _driven_acc(hal, theta1)
    _run_ticks(hal, fw, start_ms)
    st = _status_at_sync(hal, fw)
    assert (st["theta1_enabled"], st["theta1_limit"]) == (1, 0) and hal.amp[0]
    # Independent expectation: the first servo tick whose position exceeds limit_max.
    k_trip = next(k for k in range(start_ms, 10_000) if cpms * (k - start_ms) / CPU > limit_max)
    k = _run_ticks(hal, fw, 10_000, stop=lambda: fw.ch[0].faults)
    assert k == k_trip
    hal.t += 400_000
    st = _status_at_sync(hal, fw)
    assert (st["theta1_enabled"], st["theta1_limit"], st["theta1_following_error"],
            st["theta1_amp_fault"]) == (0, 1, 0, 0)
    assert st["theta2_enabled"] == 1 and st["theta2_limit"] == 0  # the other channel runs on
    assert hal.amp == [False, True] and hal.last_dac(0) == 0
    pos_trip = cpms * (k_trip - start_ms) / CPU
    assert _emcys(hal) == [(EMCY_POSITION_LIMIT, 0x81, 0, round(pos_trip / _POS_SCALE))]
    # Latched: back inside the limits, still faulted, no second EMCY, DAC stays 0.
    hal.counts = lambda t: 0
    _run_ticks(hal, fw, k + 50)
    st = _status_at_sync(hal, fw)
    assert (st["theta1_enabled"], st["theta1_limit"]) == (0, 1)
    assert len(_emcys(hal)) == 1 and hal.last_dac(0) == 0 and not hal.amp[0]


def test_overspeed_latches_amp_fault_one_emcy_and_disables() -> None:
    # A runaway amplifier: theta1 runs at 0.97 x the trip speed (no fault), then at 1.05 x,
    # however the servo drives it.  Trip speed and velocity filter from the configuration.
    theta1 = AccChannelConfig("theta1", "rot", CPU, 20.0, 3.0, ferr_limit=1.0, v_max=1.0)
    hal = DrivenHal(lambda t: 0)
    fw = _driven_acc(hal, theta1)
    cfg = fw.cfg
    assert cfg.servo_period_ns == 1_000_000  # _run_ticks' grid
    v_trip = cfg.overspeed_factor * theta1.v_max
    tick_s = cfg.servo_period_ns * 1e-9
    c_slow = math.floor(0.97 * v_trip * CPU * tick_s)  # counts per servo tick
    c_fast = math.ceil(1.05 * v_trip * CPU * tick_s)
    slow_ms, fast_ms = 20, 120

    def counts(t: int) -> int:
        k = t // 1_000_000
        return (c_slow * (min(k, fast_ms) - slow_ms) if k > slow_ms else 0) + (
            c_fast * (k - fast_ms) if k > fast_ms else 0)

    hal.counts = counts
    _run_ticks(hal, fw, fast_ms)
    st = _status_at_sync(hal, fw)
    assert fw.ch[0].faults == 0 and not _emcys(hal)
    assert (st["theta1_enabled"], st["theta1_amp_fault"]) == (1, 0) and hal.amp[0]
    # Measured velocity: the encoder speed through the first-order filter (vel_filter_hz),
    # settled at the slow speed: v_n = v_fast - (v_fast - v_slow) (1 - beta)^n.
    v_slow, v_fast = c_slow / CPU / tick_s, c_fast / CPU / tick_s
    beta = 1.0 - math.exp(-2.0 * math.pi * theta1.vel_filter_hz * tick_s)
    n_trip = next(n for n in range(1, 100) if v_fast - (v_fast - v_slow) * (1 - beta) ** n > v_trip)
    v_at_trip = v_fast - (v_fast - v_slow) * (1 - beta) ** n_trip
    k = _run_ticks(hal, fw, 10_000, stop=lambda: fw.ch[0].faults)
    assert k == fast_ms + n_trip
    hal.t += 400_000
    st = _status_at_sync(hal, fw)
    assert (st["theta1_enabled"], st["theta1_amp_fault"], st["theta1_following_error"],
            st["theta1_limit"]) == (0, 1, 0, 0)
    assert hal.amp == [False, True] and hal.last_dac(0) == 0
    [(code, reg, axis, detail)] = _emcys(hal)
    assert (code, reg, axis) == (EMCY_OVERSPEED, 0x81, 0)
    assert detail == pytest.approx(v_at_trip / _POS_SCALE, abs=1)  # rad/s in bus fixed point
    # Latched while the axis keeps running away: one EMCY, DAC 0.
    _run_ticks(hal, fw, k + 50)
    st = _status_at_sync(hal, fw)
    assert (st["theta1_enabled"], st["theta1_amp_fault"]) == (0, 1)
    assert len(_emcys(hal)) == 1 and hal.last_dac(0) == 0 and not hal.amp[0]


class FrictionSim(Sim):
    """Sim with Coulomb friction `fc` [N m] on the motor, static = kinetic, exact stick."""

    def __init__(self, fc: float, friction_ff: float) -> None:
        super().__init__()
        self.fc = fc
        chans = tuple(replace(c, friction_ff=friction_ff) for c in self.fw.cfg.channels)
        self.fw = AccFirmware(AccConfig(1, channels=chans), self)

    def sync_due(self) -> bool:
        """True when the PC's SYNC arrives now (on time: at every multiple of T_PC)."""
        return self.t % T_PC == 0

    def motor_step(self, i: int, dt_ns: int) -> None:
        dt = dt_ns * 1e-9
        u = self.kt[i] * self.volts[i] if (self.amp[i] and self.power) else 0.0
        v_free = self.v[i] + u / self.J[i] * dt  # velocity without friction
        cap = self.fc * dt / self.J[i]           # what friction can remove in dt
        self.v[i] = (0.0 if abs(v_free) <= cap
                     else v_free - math.copysign(cap, v_free))
        self.q[i] += self.v[i] * dt


def _triangle(t: float) -> tuple[float, float]:
    """A slow back-and-forth (2e-3 rad/s, reversal every second): friction's worst case."""
    s = (t - 0.2) % 2.0
    x = 2e-3 * (s if s < 1.0 else 2.0 - s) if t > 0.2 else 0.0
    return (x, -x)


@pytest.mark.parametrize("ff", [0.0, 4.0])
def test_friction_feedforward_adds_coulomb_along_the_reference(ff: float) -> None:
    """The DAC carries sign(v_ref) * friction_ff / torque_per_volt on top of the plain law
    (same state, same set-point: only the feed-forward differs), and none at rest."""
    plain, comp = FrictionSim(0.0, 0.0), FrictionSim(0.0, ff)
    for sim in (plain, comp):
        sim.boot()
        sim.run(100_000_000)
        at_rest = sim.volts[0]
        assert sim.fw.ch[0].v == 0.0
        sim.run(300_000_000, lambda t: (0.01 * t, -0.01 * t))
    assert at_rest == pytest.approx(0.0, abs=1e-3)
    # q and v differ a little once the feed-forward acted: compare the law term by term
    c = comp.fw.ch[0]
    assert c.v > 0.0
    lsb = 10.0 / 32767
    dv = comp.volts[0] - plain.volts[0]
    expect = ff / comp.kt[0]
    pid_diff = (c.kp * (plain.fw.ch[0].pos - c.pos) + c.kd * (plain.fw.ch[0].vel - c.vel)
                + c.ki * (c.integ - plain.fw.ch[0].integ)) / comp.kt[0]
    assert dv == pytest.approx(expect + pid_diff, abs=2 * lsb)


def test_friction_feedforward_removes_the_reversal_stick() -> None:
    """Against 3 N m of Coulomb friction the plain PID sticks at every reversal of a slow
    triangle and lags; the feed-forward (the friction's value) cuts the worst error 3x."""
    worst = {}
    for ff in (0.0, 3.0):
        sim = FrictionSim(3.0, ff)
        sim.boot()
        log = sim.run(4_500_000_000, _triangle)
        worst[ff] = max(abs(q[0] - _triangle(t * 1e-9)[0]) for t, q in log
                        if t > 400_000_000)
    assert worst[0.0] > 3.0 * worst[3.0], worst
