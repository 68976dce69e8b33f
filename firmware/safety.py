"""Safety Processor firmware behind `hal.SafetyHal` (paper section 2.0).

Handlers
    on_reset()               boot: relay permit low until a first good sample, NMT boot-up
    on_sample(counts)        A/D-complete interrupt (1 kHz): scale, stop / pause / guard
                             monitor, publish the force block and status to the DPM
    on_frame(can_id, data)   NMT; SYNC: latch redundant encoders, send SP_ENC_A/B, SP_STATUS;
                             ACCn_POSITION: cross-check against the redundant encoders;
                             ACC heartbeats: consumer watchdogs
    on_tick()                not used (the A/D interrupt is the SP's periodic activity)

The force stop threshold is the SP's own (configuration, never read from the PC): above it the
SP drops the relay permit, which opens the motor power relay; the permit comes back only once
the force is below the threshold again, and only the operator's power-on button then closes
the relay.  The pause threshold and guarded-move threshold are written by the PC in the DPM.
The other monitors (encoder cross-check, silent or lost ACC, lost SYNC, PC watchdog) are
latched trips (`firmware.sp_monitors.TripLatches`); docs/safety.md lists them all.
"""

from __future__ import annotations

import math
from typing import Final

from firmware import canmatrix as cm
from firmware import dpm_map as dm
from firmware.canopen import NmtSlave
from firmware.dpm_map import (
    CONTROL_CLEAR_PAUSE,
    CONTROL_GUARD_ENABLE,
    CONTROL_PAUSE_CHECK,
    FORCE_SEQ,
    FORCE_SEQ_END,
    FORCE_T_LO,
    PC_PAUSE_THRESHOLD,
    SEM_FORCE,
    SP_HEARTBEAT,
    SP_STATUS,
    STATUS_ENC_MISMATCH,
    STATUS_GUARD,
    STATUS_PAUSE,
    STATUS_PAUSE_CHECK,
    STATUS_PERMIT,
    STATUS_POWER,
    STATUS_STOP,
)
from firmware.objdict import sp_dictionary
from firmware.registers import wrap_delta32
from firmware.safety_config import SafetyConfig
from firmware.sp_monitors import TRIP_REGISTER_BITS, EncoderCheck, TripLatches

EMCY_FORCE_STOP = 0xFF10
EMCY_ENCODER_MISMATCH = 0xFF20
EMCY_PC_WATCHDOG = 0xFF30
EMCY_HEARTBEAT_LOST = 0xFF40
EMCY_SYNC_LOST = 0xFF50

_ACC_POS_AXES = {cm.TPDO_BASE[0] + n: tuple(a for a, k in cm.ACC_CHANNELS[n] if k != "rpm")
                 for n in cm.ACC_CHANNELS}
# Per ACCn_POSITION id: (axis name, index in cm.AXES, bus scale) of each joint it reports.
_ACC_POS_CHECK = {cid: tuple((a, cm.AXES.index(a), cm.KIND_SCALE[cm.AXIS_KIND[a]]) for a in axes)
                  for cid, axes in _ACC_POS_AXES.items()}
_AXIS_SCALE = tuple(cm.KIND_SCALE[cm.AXIS_KIND[a]] for a in cm.AXES[:5])
_OPERATIONAL = cm.STATE_OPERATIONAL
_FORCE_SCALE_N = dm.FORCE_SCALE_N
# SP_STATUS.force_mag fixed point, from the CAN matrix (raw = |F| / scale, unsigned, saturated).
_FORCE_MAG = {s.name: s for s in cm.message("SP_STATUS").signals}["force_mag"]
_FORCE_MAG_SCALE = _FORCE_MAG.scale
_FORCE_MAG_MAX = (1 << _FORCE_MAG.length) - 1
_TORQUE_SCALE_NM = dm.TORQUE_SCALE_NM
# DPM force block words per count: three forces, three torques.
_WORD_SCALE: Final[tuple[float, ...]] = (_FORCE_SCALE_N,) * 3 + (_TORQUE_SCALE_NM,) * 3
_CHANNELS: Final[int] = 6  # Fx Fy Fz Mx My Mz
# The force block's data words, FORCE_T_LO .. FORCE_FT + 5, and where counts and values start.
_DATA_WORDS: Final[int] = dm.FORCE_FT + _CHANNELS - FORCE_T_LO
_RAW_AT: Final[int] = dm.FORCE_RAW - FORCE_T_LO
_FT_AT: Final[int] = dm.FORCE_FT - FORCE_T_LO


def _w16(v: int) -> int:
    return v & 0xFFFF


def _sat16(v: int) -> int:
    """A signed count saturated to +-32767 (the full-scale reading), as its 16-bit word."""
    return max(-32767, min(32767, v)) & 0xFFFF


class SafetyFirmware:
    """The Safety Processor's program."""

    def __init__(self, cfg: SafetyConfig, hal) -> None:  # hal: firmware.hal.SafetyHal
        self.cfg = cfg
        self.hal = hal
        self.nmt = NmtSlave(cfg.node_id, hal, cfg.heartbeat_period_ns, self.on_reset,
                            sp_dictionary(cfg))
        lsb = cfg.ad_range_v / (1 << (cfg.ad_bits - 1))
        self._lsb_v = lsb
        self._gain: tuple[float, ...] = cfg.force_gain
        self._off: tuple[float, ...] = cfg.force_offset_v
        # What the 1 kHz sample reads of the configuration, as typed attributes: the config
        # is a frozen, interpreted dataclass (each of its attribute reads a dict lookup) that
        # nothing replaces after construction.
        self._stop_th: float = cfg.stop_threshold_n
        self._pause_default_th: float = cfg.pause_threshold_default_n
        self._relay_open_timeout_ns: int = cfg.relay_open_timeout_ns
        self._pc_watchdog_ns: int = cfg.pc_watchdog_ns
        self._pc_watchdog_trips_relay: bool = cfg.pc_watchdog_trips_relay
        self._acc_hb_timeout_ns: int = cfg.acc_heartbeat_timeout_ns
        self._sync_timeout_ns: int = cfg.sync_timeout_ns
        self._enc_a = cm.message("SP_ENC_A").codec
        self._enc_b = cm.message("SP_ENC_B").codec
        self._status_codec = cm.message("SP_STATUS").codec
        self._pos_codecs = {cm.TPDO_BASE[0] + n: cm.message(f"{cm.NODE_NAMES[n]}_POSITION").codec
                            for n in cm.ACC_CHANNELS}
        self._reset_state()

    def _reset_state(self) -> None:
        self.seq = 0
        self.sem_busy = 0  # samples not published because the PC held the semaphore
        self.samples = 0
        self.force: tuple[float, ...] = (0.0,) * 6
        self.force_mag_n = 0.0
        self.pause = False
        self.stop = False
        self._stop_ns = 0  # when the stop latched
        self._stop_power_off = False  # power seen off since the stop latched
        self._relay_stuck_reported = False
        self.guard = False
        self.pause_check = False
        self.permit = False
        self.mismatch = False
        self.trips = TripLatches(self.hal.report, self.nmt.emcy, self._trips_changed)
        self.enc_check = EncoderCheck(self.cfg.enc_tolerance, self.cfg.enc_window_syncs)
        self._have_sample = False
        self._clear_prev = False
        self._pc_hb: int | None = None  # the PC's heartbeat word last seen
        self._pc_hb_ns = 0
        self._enc_raw = [0] * 5
        self._enc_counts = [0] * 5
        self.red_pos = [0.0] * 5  # redundant positions latched at the last SYNC
        self._silent = {n: -1 for n in cm.ACC_CHANNELS}  # SYNCs since report, -1 unarmed
        self._hb_ns: dict[int, int] = {}  # ACC node -> time of its last heartbeat (armed)
        self._sync_ns = 0  # time of the last SYNC while operational, 0 = not armed
        self._stop_threshold_raw = round(self.cfg.stop_threshold_n / dm.FORCE_SCALE_N)
        self._status_written: int | None = None  # SP_STATUS as last written to the DPM

    # -- handlers ----------------------------------------------------------------------------
    def on_reset(self) -> None:
        self._reset_state()
        self.hal.set_relay_permit(False)
        for i in range(5):
            raw = self.hal.read_redundant_encoder(i)
            self._enc_raw[i] = raw
            self._enc_counts[i] = raw
            self.red_pos[i] = raw / self.cfg.redundant_counts_per_unit[i]
        self.hal.dpm_write(dm.SP_STOP_THRESHOLD, [_w16(self._stop_threshold_raw)])
        self.nmt.reset()
        # Only what `on_frame` consumes raises a receive interrupt (the controller's filter).
        self.hal.can_accept(self.nmt.rx_ids | {cm.SYNC_ID, *self._pos_codecs,
                                               *(cm.HEARTBEAT_BASE + n for n in self._silent)})

    def on_tick(self) -> None:
        """Unused: all periodic work hangs off the A/D interrupt."""

    def on_sample(self, counts: tuple[int, ...]) -> None:
        """A/D conversion complete: 6 signed counts Fx Fy Fz Mx My Mz.

        1 kHz hot path: one clock read, one power read, one DPM block read;
        SP_STATUS and SP_STOP_THRESHOLD are rewritten only when the status word changed
        (SP_HEARTBEAT, the sample counter, is written every sample, as is the force block).
        The PC watchdog, the relay permit and the status word each have one definition
        (`_watchdog`, `_update_permit`, `status_word`), shared with the CAN-side handlers.
        """
        hal = self.hal
        if len(counts) != _CHANNELS:
            raise ValueError(f"on_sample: {_CHANNELS} counts expected, got {len(counts)}")
        lsb, off, gain = self._lsb_v, self._off, self._gain
        f = [(counts[i] * lsb - off[i]) * gain[i] for i in range(_CHANNELS)]
        self.force = tuple(f)
        f0, f1, f2 = f[0], f[1], f[2]
        mag = math.sqrt(f0 * f0 + f1 * f1 + f2 * f2)
        self.force_mag_n = mag
        self.samples += 1
        # Typed (the HAL is not): what is computed from them below is native arithmetic.
        now: int = hal.now_ns()

        # Stop first: nothing below may delay opening the relay.  Stop iff |F| >= threshold,
        # the exact complement of the permit's |F| < threshold.
        power: bool = hal.power_sensed()
        stop_th = self._stop_th
        if self.stop and not power:
            self._stop_power_off = True
        if mag >= stop_th:
            if not self.stop:
                self.stop = True
                self._stop_ns = now
                self._stop_power_off = not power
                self._relay_stuck_reported = False
                hal.report("force_stop", force_n=mag, threshold_n=stop_th)
                self.nmt.emcy.raise_error(EMCY_FORCE_STOP, TRIP_REGISTER_BITS, 0xFF,
                                          round(mag / dm.FORCE_SCALE_N), key="force_stop")
        elif self.stop and power and self._stop_power_off:
            # Below the threshold, the relay did open, and the operator has re-closed it.
            self.stop = False
            self.nmt.emcy.clear(key="force_stop")
        if (self.stop and power and not self._stop_power_off and not self._relay_stuck_reported
                and now - self._stop_ns > self._relay_open_timeout_ns):
            # The permit is low but the rail is still live: welded relay.  The stop stays
            # latched (the PC keeps seeing STOP) until power has really been off.
            self._relay_stuck_reported = True
            hal.report("relay_not_open", force_n=mag, since_ns=now - self._stop_ns)
        self._have_sample = True

        # What the PC wrote: thresholds, control bits, its heartbeat (one block read).
        pc_words: list[int] = hal.dpm_read(PC_PAUSE_THRESHOLD, 4)
        pause_raw, guard_raw, control, pc_hb = pc_words
        self._watchdog(pc_hb, now)
        self._timeouts(now)
        if self.trips.active:
            self.trips.release(power)
        self._update_permit(mag)
        pause_th = pause_raw * _FORCE_SCALE_N if pause_raw else self._pause_default_th
        check = bool(control & CONTROL_PAUSE_CHECK)
        clear = bool(control & CONTROL_CLEAR_PAUSE)
        if clear and not self._clear_prev:
            self.pause = False
        self._clear_prev = clear
        if check and mag > pause_th and not self.pause:
            self.pause = True
            hal.report("force_pause", force_n=mag, threshold_n=pause_th)
        if control & CONTROL_GUARD_ENABLE and guard_raw:
            if mag > guard_raw * _FORCE_SCALE_N:
                self.guard = True
        else:
            self.guard = False

        # Force block under the semaphore.
        if hal.dpm_sem_request(SEM_FORCE):
            seq = self.seq = (self.seq + 1) & 0xFFFF
            t_us = (now // 1000) & 0xFFFF_FFFF
            # Time, raw counts, scaled values (dpm_map.py: FORCE_T_LO .. FORCE_FT + 5).
            block = [0] * _DATA_WORDS
            block[0] = t_us & 0xFFFF
            block[1] = t_us >> 16
            for i in range(_CHANNELS):
                block[_RAW_AT + i] = counts[i] & 0xFFFF
                block[_FT_AT + i] = _sat16(round(f[i] / _WORD_SCALE[i]))
            # Seqlock order: trailing copy first, data, leading sequence word last (dpm_map.py).
            hal.dpm_write(FORCE_SEQ_END, [seq])
            hal.dpm_write(FORCE_T_LO, block)
            hal.dpm_write(FORCE_SEQ, [seq])
            hal.dpm_sem_release(SEM_FORCE)
        else:
            self.sem_busy += 1
        self.pause_check = check
        status = self.status_word(power)
        if status != self._status_written:
            self._status_written = status
            hal.dpm_write(SP_STATUS, [status, _w16(self._stop_threshold_raw),
                                         self.samples & 0xFFFF])
        else:  # status and stop threshold already hold these values
            hal.dpm_write(SP_HEARTBEAT, [self.samples & 0xFFFF])
        if now >= self.nmt.next_heartbeat_ns:  # nmt.tick(now) has nothing to do before that
            self.nmt.tick(now)

    def on_frame(self, can_id: int, data: bytes) -> None:
        if can_id == cm.SYNC_ID:
            self._on_sync()
        elif can_id in self._pos_codecs:
            if self.nmt.operational:
                self.nmt.sdo.pdo_image(can_id, data)
                self._cross_check(can_id, data)
        elif can_id - cm.HEARTBEAT_BASE in self._silent:
            node = can_id - cm.HEARTBEAT_BASE
            self._hb_ns[node] = self.hal.now_ns()
            self.trips.cause_gone(f"{cm.NODE_NAMES[node]}_heartbeat")
        else:
            self.nmt.handle_frame(can_id, data)

    @property
    def pc_watchdog_expired(self) -> bool:
        return "pc_watchdog" in self.trips

    # -- pieces ------------------------------------------------------------------------------
    def status_word(self, power: bool) -> int:
        """SP_STATUS bits (dpm_map.STATUS_*)."""
        return ((STATUS_PAUSE if self.pause else 0) | (STATUS_STOP if self.stop else 0)
                | (STATUS_PERMIT if self.permit else 0) | (STATUS_POWER if power else 0)
                | (STATUS_GUARD if self.guard else 0)
                | (STATUS_ENC_MISMATCH if self.mismatch else 0)
                | (STATUS_PAUSE_CHECK if self.pause_check else 0))

    def _watchdog(self, pc_hb: int, now: int) -> None:
        if pc_hb != self._pc_hb:
            if self._pc_hb is not None or pc_hb != 0:
                self._pc_hb_ns = now  # armed once the PC has written a heartbeat
            self._pc_hb = pc_hb
            self.trips.cause_gone("pc_watchdog")
            return
        limit = self._pc_watchdog_ns
        if limit and self._pc_hb_ns and now - self._pc_hb_ns > limit:
            self.trips.trip("pc_watchdog", self._pc_watchdog_trips_relay,
                            (EMCY_PC_WATCHDOG, 0xFF, 0), silent_ns=now - self._pc_hb_ns)

    def _timeouts(self, now: int) -> None:
        """Heartbeat consumers of the ACCs and the SYNC watchdog (armed by a first frame)."""
        limit = self._acc_hb_timeout_ns
        if limit:
            for node, t in self._hb_ns.items():
                if now - t > limit:
                    self.trips.trip(f"{cm.NODE_NAMES[node]}_heartbeat", True,
                                    (EMCY_HEARTBEAT_LOST, 0xFF, node), node=node,
                                    silent_ns=now - t)
        sync_limit = self._sync_timeout_ns
        if sync_limit and self._sync_ns and now - self._sync_ns > sync_limit:
            self.trips.trip("sync_lost", True, (EMCY_SYNC_LOST, 0xFF, 0),
                            silent_ns=now - self._sync_ns)

    def _update_permit(self, mag: float) -> None:
        ok = self._have_sample and mag < self._stop_th and not self.trips.holds_relay
        if ok != self.permit:
            self.permit = ok
            self.hal.set_relay_permit(ok)
            self.hal.report("relay_permit", on=ok)

    def _trips_changed(self) -> None:
        # STATUS_ENC_MISMATCH: the cross-check failed or an ACC stopped reporting (latched).
        self.mismatch = any(n == "encoder_mismatch" or n.endswith("_silent")
                            for n in self.trips.active)
        self._update_permit(self.force_mag_n)

    def _on_sync(self) -> None:
        hal = self.hal
        enc_raw, enc_counts, red_pos = self._enc_raw, self._enc_counts, self.red_pos
        cpu = self.cfg.redundant_counts_per_unit
        for i in range(5):
            raw = hal.read_redundant_encoder(i)
            enc_counts[i] += wrap_delta32(raw, enc_raw[i])
            enc_raw[i] = raw
            red_pos[i] = enc_counts[i] / cpu[i]
        if self.nmt.state == _OPERATIONAL:
            self._sync_ns = hal.now_ns()
            self.trips.cause_gone("sync_lost")
        silent = self._silent
        limit = self.cfg.acc_silent_syncs
        for n, k in silent.items():
            if k >= 0:
                silent[n] = k + 1
                if k + 1 > limit:
                    name = cm.NODE_NAMES[n]
                    self.trips.trip(f"{name}_silent", self.cfg.mismatch_trips_relay,
                                    (EMCY_ENCODER_MISMATCH, 0xFF, n), node=n, syncs=k + 1)
        if self.nmt.state != _OPERATIONAL:
            return
        sc = _AXIS_SCALE
        rp0, rp1, rp2, rp3, rp4 = (round(red_pos[0] / sc[0]), round(red_pos[1] / sc[1]),
                                   round(red_pos[2] / sc[2]), round(red_pos[3] / sc[3]),
                                   round(red_pos[4] / sc[4]))
        node = self.cfg.node_id
        pdo = self.nmt.pdo
        pdo(cm.TPDO_BASE[0] + node, self._enc_a.pack(rp0, rp1))
        pdo(cm.TPDO_BASE[1] + node, self._enc_b.pack(rp2, rp3))
        power = hal.power_sensed()
        pdo(cm.TPDO_BASE[2] + node, self._status_codec.pack(
            rp4, self.pause, self.stop, self.permit, power, self.mismatch, self.pause_check,
            min(_FORCE_MAG_MAX, round(self.force_mag_n / _FORCE_MAG_SCALE)), self.seq & 0xFF))

    def _cross_check(self, can_id: int, data: bytes) -> None:
        node = can_id - cm.TPDO_BASE[0]
        self._silent[node] = 0
        self.trips.cause_gone(f"{cm.NODE_NAMES[node]}_silent")
        raw = self._pos_codecs[can_id].unpack(bytes(data))
        red_pos, check = self.red_pos, self.enc_check
        for (name, i, scale), r in zip(_ACC_POS_CHECK[can_id], raw, strict=False):
            diff = r * scale - red_pos[i]
            if check.check(i, diff):
                self.trips.trip("encoder_mismatch", self.cfg.mismatch_trips_relay,
                                (EMCY_ENCODER_MISMATCH, i, round(diff / scale)),
                                axis=name, diff=diff)
        if "encoder_mismatch" in self.trips and check.all_clean():
            # Every axis clean for its window; released once the power is off (trips.release).
            self.trips.cause_gone("encoder_mismatch")
