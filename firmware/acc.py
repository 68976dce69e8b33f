"""Axis Control Card firmware: two-channel position servo at 1 kHz behind `hal.AccHal`.

Handlers
    on_reset()               boot: absolute encoder positions, amplifiers off, NMT boot-up
    on_tick()                servo interrupt: encoders, set-point interpolation, PID + FF, DAC,
                             fault checks, heartbeat
    on_frame(can_id, data)   NMT, SYNC (latch and send TPDO1/TPDO2), RPDO1 set-points,
                             RPDO2 control

Set-point timing (docs/firmware.md): at RT tick k the PC sends SYNC_k, then (after its compute
time) the set-point S_k+1 it wants the axis to reach at SYNC_k+1.  The ACC interpolates
linearly from wherever its reference is when S_k+1 arrives to S_k+1 at t(SYNC_k) + T_pc, where
T_pc is the SYNC period measured on the ACC's own clock.  If the next set-point is late (PC
jitter, lost frame) the reference keeps its slope for at most `extrapolate_max_ns`, then holds.
A set-point arriving half a period or more after the last SYNC (very late, or its SYNC is
late) is reached one period after its arrival.
Velocity feed-forward is the segment slope; acceleration feed-forward is the change of slope
between consecutive segments divided by T_pc.

Gains come from pole placement on the nominal rigid inertia J (output units):
    J s^3 + Kd s^2 + Kp s + Ki = J (s + a w)(s^2 + 2 z w s + w^2),   w = 2 pi bandwidth
so they stay right for whatever plant numbers the harness passes.  The configuration
(`AccChannelConfig`, `AccConfig`, importable from here too) lives in `firmware.acc_config`.
"""

from __future__ import annotations

import math
from typing import Final

from firmware import canmatrix as cm
from firmware.acc_config import AccChannelConfig, AccConfig
from firmware.canopen import NmtSlave
from firmware.objdict import acc_dictionary
from firmware.registers import wrap_delta32

_OPERATIONAL: Final = cm.STATE_OPERATIONAL
_DAC_UNKNOWN: Final = 1 << 40  # `_Channel.dac` before the first write: no code equals it

# Fault bits per channel (latched until a fault-reset edge).
FAULT_FOLLOWING = 1
FAULT_LIMIT = 2
FAULT_AMP = 4  # overspeed: the amplifier is not doing what it is told (runaway)

# CiA 301 / 402 emergency error codes.
EMCY_FOLLOWING_ERROR = 0x8611
EMCY_POSITION_LIMIT = 0x8612
EMCY_OVERSPEED = 0x8400
_EMCY_CODE = {FAULT_FOLLOWING: EMCY_FOLLOWING_ERROR, FAULT_LIMIT: EMCY_POSITION_LIMIT,
              FAULT_AMP: EMCY_OVERSPEED}
_FAULT_NAME = {FAULT_FOLLOWING: "following_error", FAULT_LIMIT: "joint_limit",
               FAULT_AMP: "overspeed"}
_FERR_SCALE = {"rot": 1e-6, "lin": 1e-7, "rpm": 1.0}  # ACCn_STATUS ferr fixed point
_EMCY_REGISTER = 0x81  # error register bits of an axis fault: generic + manufacturer-specific


class _Channel:
    """Run-time state of one channel (firmware variables, floats in output units)."""

    __slots__ = ("cfg", "scale", "kp", "ki", "kd", "inv_tpv", "beta", "last_raw", "counts",
                 "pos", "vel", "integ", "active", "enable_req", "faults", "emcy_sent",
                 "p0", "t0", "v", "t_end", "a_ff", "target", "volts", "rpm_cmd",
                 "ferr_sync", "is_rpm", "cpu", "inertia", "gravity", "ferr_limit",
                 "limit_min", "limit_max", "v_trip", "dac", "probe_ferr", "probe_dac",
                 "fric", "fric_slope")

    def __init__(self, cfg: AccChannelConfig, servo_period_s: float,
                 overspeed_factor: float = 1.5) -> None:
        self.cfg = cfg
        self.scale = cm.KIND_SCALE[cfg.kind]
        self.kp, self.ki, self.kd = cfg.gains() if cfg.kind != "rpm" else (0.0, 0.0, 0.0)
        self.inv_tpv = 1.0 / cfg.torque_per_volt if cfg.torque_per_volt else 0.0
        self.beta = 1.0 - math.exp(-2.0 * math.pi * cfg.vel_filter_hz * servo_period_s)
        # Configuration copied into slots: the 1 kHz path reads no dataclass attributes.
        self.is_rpm = cfg.kind == "rpm"
        self.cpu = cfg.counts_per_unit
        self.inertia = cfg.inertia
        self.gravity = cfg.gravity_load
        self.fric = cfg.friction_ff
        self.fric_slope = cfg.friction_ff / cfg.friction_ff_vel
        self.ferr_limit = cfg.ferr_limit
        self.limit_min = cfg.limit_min
        self.limit_max = cfg.limit_max
        self.v_trip = overspeed_factor * cfg.v_max
        self.dac = _DAC_UNKNOWN  # last DAC counts written (unknown: the next write goes out)
        self.probe_ferr = f"{cfg.name}.ferr"
        self.probe_dac = f"{cfg.name}.dac_v"
        self.last_raw = 0
        self.counts = 0
        self.pos = 0.0
        self.vel = 0.0
        self.integ = 0.0
        self.active = False
        self.enable_req = False
        self.faults = 0
        self.emcy_sent = 0
        # Interpolation segment: ref(t) = p0 + v * (t - t0), valid until t_end (+ extrapolation)
        self.p0 = 0.0
        self.t0 = 0
        self.v = 0.0
        self.t_end = 0
        self.a_ff = 0.0
        self.target = 0.0
        self.volts = 0.0
        self.rpm_cmd = 0.0
        self.ferr_sync = 0.0


class AccFirmware:
    """The servo card's program.  See the module docstring for the timing."""

    def __init__(self, cfg: AccConfig, hal) -> None:  # hal: firmware.hal.AccHal
        self.cfg = cfg
        self.hal = hal
        self.node_id = cfg.node_id
        self.name = cm.NODE_NAMES[cfg.node_id]
        tick_s = cfg.servo_period_ns * 1e-9
        self._tick_s = tick_s
        self._extrap_ns = cfg.extrapolate_max_ns
        self.ch = [_Channel(c, tick_s, cfg.overspeed_factor) for c in cfg.channels]
        self.nmt = NmtSlave(cfg.node_id, hal, cfg.heartbeat_period_ns, self.on_reset,
                            acc_dictionary(cfg))
        self._dac_per_volt = ((1 << (cfg.dac_bits - 1)) - 1) / cfg.dac_volts
        self._dac_max = (1 << (cfg.dac_bits - 1)) - 1
        self._dac_lim = cfg.dac_volts
        self._sp_id = cm.RPDO_BASE[0] + cfg.node_id
        self._ctl_id = cm.RPDO_BASE[1] + cfg.node_id
        self._sp_codec = cm.message(f"{self.name}_SETPOINT").codec
        self._ctl_codec = cm.message(f"{self.name}_CONTROL").codec
        self._pos_id = cm.TPDO_BASE[0] + cfg.node_id
        self._st_id = cm.TPDO_BASE[1] + cfg.node_id
        self._pos_codec = cm.message(f"{self.name}_POSITION").codec
        self._st_codec = cm.message(f"{self.name}_STATUS").codec
        self.t_sync_ns: int | None = None
        self.pc_period_est_ns = float(cfg.pc_period_ns)
        self._fault_reset_prev = False
        self._power = False
        self.sync_count = 0

    # -- handlers ----------------------------------------------------------------------------
    def on_reset(self) -> None:
        """Power-on: encoders are absolute at boot (counters preset by the homing hardware)."""
        for i, c in enumerate(self.ch):
            raw = self.hal.read_encoder(i)
            c.last_raw = raw
            c.counts = raw
            c.pos = raw / c.cfg.counts_per_unit if c.cfg.counts_per_unit else 0.0
            c.vel = c.integ = c.v = c.a_ff = c.volts = c.rpm_cmd = 0.0
            c.active = c.enable_req = False
            c.faults = c.emcy_sent = 0
            c.p0 = c.target = c.pos
            self.hal.set_amp_enable(i, False)
            self.hal.write_dac(i, 0)
            c.dac = 0
        self.t_sync_ns = None
        self.pc_period_est_ns = float(self.cfg.pc_period_ns)
        self._fault_reset_prev = False
        self.nmt.reset()
        # Only what `on_frame` consumes raises a receive interrupt (the controller's filter).
        self.hal.can_accept(self.nmt.rx_ids | {cm.SYNC_ID, self._sp_id, self._ctl_id})

    def on_tick(self) -> None:
        """Servo interrupt.

        The hot path of the whole system (1 kHz per card), written flat: every HAL method is
        called at most once per channel, configuration lives in `_Channel` slots, nothing is
        allocated, and a DAC write is skipped when the counts equal the last ones written (the
        DAC holds them).  Per channel: encoder (the only place the servo's position and
        velocity state is updated), activation, then the spindle's open-loop command or the
        position loop: reference (`_ref`, the one definition of the interpolation, also used
        at SYNC and set-point reception), fault checks, control law, conditional
        integration; both end in `_dac`, the one DAC write (saturate, round, skip if
        unchanged).  `_ref` and `_dac` are called as methods, not through locals: compiled,
        a bound method in a local is a generic call that boxes its floats and its result.
        """
        hal = self.hal
        now = hal.now_ns()
        power = hal.power_ok()
        self._power = power
        nmt = self.nmt
        operational = nmt.state == _OPERATIONAL
        tick_s = self._tick_s
        lim = self._dac_lim
        i = 0
        for c in self.ch:
            cpu = c.cpu
            if cpu:
                raw = hal.read_encoder(i)
                c.counts += wrap_delta32(raw, c.last_raw)
                c.last_raw = raw
                pos = c.counts / cpu
                c.vel += c.beta * ((pos - c.pos) / tick_s - c.vel)
                c.pos = pos
            want = c.enable_req and power and operational and c.faults == 0
            if want != c.active:
                self._activate(i, c, want, now)
            if not c.active:
                i += 1
                continue
            if c.is_rpm:
                self._dac(i, c, c.rpm_cmd * c.inv_tpv)
                i += 1
                continue
            ref, vref = self._ref(c, now)
            pos = c.pos
            e = ref - pos
            vel = c.vel
            if abs(e) > c.ferr_limit:
                self._fault(i, c, FAULT_FOLLOWING, e)
            elif not c.limit_min <= pos <= c.limit_max:
                self._fault(i, c, FAULT_LIMIT, pos)
            elif abs(vel) > c.v_trip:
                self._fault(i, c, FAULT_AMP, vel)
            else:
                a_ff = c.a_ff if vref != 0.0 else 0.0
                # Coulomb feed-forward along the reference's direction, ramped near rest
                f_ff = c.fric_slope * vref
                f_ff = c.fric if f_ff > c.fric else (-c.fric if f_ff < -c.fric else f_ff)
                volts = (c.inertia * a_ff + c.kp * e + c.kd * (vref - vel) + c.ki * c.integ
                         + c.gravity + f_ff) * c.inv_tpv
                # Conditional integration: stop integrating while the DAC is saturated in the
                # direction the error would push it (no windup against the amplifier limit).
                if volts >= lim:
                    if not e > 0.0:
                        c.integ += e * tick_s
                elif volts <= -lim:
                    if not e < 0.0:
                        c.integ += e * tick_s
                else:
                    c.integ += e * tick_s
                self._dac(i, c, volts)
            i += 1
        if now >= nmt.next_heartbeat_ns:  # nmt.tick(now) has nothing to do before that
            nmt.tick(now)

    def on_frame(self, can_id: int, data: bytes) -> None:
        if can_id == cm.SYNC_ID:
            self._on_sync()
        elif can_id == self._sp_id:
            if self.nmt.operational:
                self.nmt.sdo.pdo_image(can_id, data)
                self._on_setpoint(data)
        elif can_id == self._ctl_id:
            if self.nmt.operational:
                self.nmt.sdo.pdo_image(can_id, data)
                self._on_control(data)
        else:
            self.nmt.handle_frame(can_id, data)

    # -- servo -------------------------------------------------------------------------------
    def _ref(self, c: _Channel, t: int) -> tuple[float, float]:
        """Interpolated reference and its slope at board time t: the segment's line until
        `t_end + extrapolate_max_ns`, then held there with zero slope."""
        t_hold = c.t_end + self._extrap_ns
        if t <= t_hold:
            return c.p0 + c.v * (t - c.t0) * 1e-9, c.v
        return c.p0 + c.v * (t_hold - c.t0) * 1e-9, 0.0

    def _dac(self, i: int, c: _Channel, volts: float) -> None:
        """The one DAC write: saturate at +-dac_volts, round to counts, skip if unchanged."""
        lim = self._dac_lim
        volts = lim if volts > lim else (-lim if volts < -lim else volts)
        c.volts = volts
        counts = round(volts * self._dac_per_volt)
        if counts != c.dac:  # the DAC holds its value: an unchanged write is skipped
            c.dac = counts
            self.hal.write_dac(i, counts)

    def _activate(self, i: int, c: _Channel, on: bool, now: int) -> None:
        c.active = on
        c.integ = 0.0
        # Start (or stop) from where the axis is: the reference never jumps.
        c.p0 = c.target = c.pos
        c.t0 = c.t_end = now
        c.v = c.a_ff = 0.0
        if not on:
            self.hal.write_dac(i, 0)
            c.dac = 0
            c.volts = 0.0
        self.hal.set_amp_enable(i, on)

    def _fault(self, i: int, c: _Channel, bit: int, value: float) -> None:
        c.faults |= bit
        self._activate(i, c, False, self.hal.now_ns())
        if not c.emcy_sent & bit:
            c.emcy_sent |= bit
            detail = round(value / c.scale) if c.cfg.kind != "rpm" else round(value)
            detail = max(-(1 << 31), min((1 << 31) - 1, detail))
            self.nmt.emcy.raise_error(_EMCY_CODE[bit], _EMCY_REGISTER, i, detail)
            self.hal.report("acc_fault", axis=c.cfg.name, fault=_FAULT_NAME[bit], value=value)

    # -- frames ------------------------------------------------------------------------------
    def _on_sync(self) -> None:
        now = self.hal.now_ns()
        if self.t_sync_ns is not None:
            dt = now - self.t_sync_ns
            nom = self.cfg.pc_period_ns
            if 0.5 * nom < dt < 1.5 * nom:  # ignore missed or doubled SYNCs
                self.pc_period_est_ns += 0.05 * (dt - self.pc_period_est_ns)
        self.t_sync_ns = now
        self.sync_count += 1
        c0, c1 = self.ch
        pos0, ferr0 = self._sync_channel(0, c0, now)
        pos1, ferr1 = self._sync_channel(1, c1, now)
        if self.nmt.state != _OPERATIONAL:
            return
        hal = self.hal
        pdo = self.nmt.pdo
        pdo(self._pos_id, self._pos_codec.pack(pos0, pos1))
        f0, f1 = c0.faults, c1.faults
        pdo(self._st_id, self._st_codec.pack(
            c0.active, bool(f0 & FAULT_FOLLOWING), bool(f0 & FAULT_LIMIT), bool(f0 & FAULT_AMP),
            c1.active, bool(f1 & FAULT_FOLLOWING), bool(f1 & FAULT_LIMIT), bool(f1 & FAULT_AMP),
            self._power, ferr0, ferr1))
        for c in self.ch:
            if not c.is_rpm:
                hal.probe(c.probe_ferr, c.ferr_sync)
            hal.probe(c.probe_dac, c.volts)

    def _sync_channel(self, i: int, c: _Channel, now: int) -> tuple[int, int]:
        """Latch channel i at the SYNC instant: (TPDO1 raw position, TPDO2 raw ferr).

        The counter is latched for the TPDOs only (a real ACC latches it in hardware at SYNC):
        the servo's own position and velocity state is updated by `on_tick` alone, so a SYNC
        arriving between two servo ticks never splits a tick's position change.
        """
        if c.is_rpm:
            if c.cpu:  # an encoder is wired: measured speed (servo-tick estimate)
                return round(c.vel * 60.0), 0
            # No tachometer: the speed commanded to the amplifier (0 while disabled,
            # saturated at the DAC's full scale).
            return round(c.volts * c.cfg.torque_per_volt), 0
        raw = self.hal.read_encoder(i)
        pos = (c.counts + wrap_delta32(raw, c.last_raw)) / c.cpu
        ferr = self._ref(c, now)[0] - pos if c.active else 0.0
        c.ferr_sync = ferr
        f = round(ferr / _FERR_SCALE[c.cfg.kind])
        return round(pos / c.scale), max(-32768, min(32767, f))

    def _on_setpoint(self, data: bytes) -> None:
        raw = self._sp_codec.unpack(bytes(data))
        now = self.hal.now_ns()
        t_sync = self.t_sync_ns if self.t_sync_ns is not None else now
        period = self.pc_period_est_ns
        for c, r in zip(self.ch, raw, strict=True):
            if c.cfg.kind == "rpm":
                c.rpm_cmd = float(r)
                continue
            cfg = c.cfg
            target = min(cfg.limit_max, max(cfg.limit_min, r * c.scale))  # soft limits
            c.target = target
            if not c.active:
                continue
            p_now, v_old = self._ref(c, now)
            t_end = t_sync + round(period)
            if now - t_sync >= 0.5 * period:
                # Late in the SYNC cycle: either the set-point is very late or its SYNC is
                # (a delayed SYNC comes after the set-point for the SYNC after it).  Both
                # ways, reach it one period after it came: reaching it by the next SYNC
                # demanded a slope several times too steep, whose overshoot alternated in
                # sign from SYNC to SYNC and grew (docs/firmware.md "Set-point timing").
                t_end = now + round(period)
            remaining = t_end - now
            v_new = (target - p_now) / (remaining * 1e-9)
            c.a_ff = (v_new - v_old) / (period * 1e-9) if self.cfg.accel_feedforward else 0.0
            c.p0, c.t0, c.v, c.t_end = p_now, now, v_new, t_end

    def _on_control(self, data: bytes) -> None:
        en0, en1, fault_reset, _seq = self._ctl_codec.unpack(bytes(data))
        self.ch[0].enable_req = bool(en0)
        self.ch[1].enable_req = bool(en1)
        if fault_reset and not self._fault_reset_prev:
            had = any(c.faults for c in self.ch)
            for c in self.ch:
                c.faults = 0
                c.emcy_sent = 0
            if had:
                self.hal.report("acc_fault_reset")
                self.nmt.emcy.clear()  # EMCY 0x0000 with the register that remains
        self._fault_reset_prev = bool(fault_reset)
