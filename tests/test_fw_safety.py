"""Safety Processor firmware with a fake HAL and dual-port memory."""

from __future__ import annotations

import math

import pytest
from fakehal import FakeBoardHal

from firmware import canmatrix as cm
from firmware import dpm_map as dm
from firmware.canopen import nmt_frame
from firmware.safety import EMCY_ENCODER_MISMATCH, SafetyConfig, SafetyFirmware

CFG = SafetyConfig()
LSB_V = 10.0 / 2048  # 12-bit bipolar +-10 V


def counts_for_force(fz_n: float) -> tuple[int, ...]:
    return (0, 0, round(fz_n / 20.0 / LSB_V), 0, 0, 0)


class Hal(FakeBoardHal):
    def __init__(self) -> None:
        super().__init__()
        self.mem = [0] * dm.DPM_WORDS
        self.sem_owner: int | None = None  # None free, 1 the other port holds it
        self.permit: bool | None = None
        self.power = False
        self.red = [0] * 5

    def read_redundant_encoder(self, axis: int) -> int:
        return self.red[axis]

    def set_relay_permit(self, on: bool) -> None:
        self.permit = on
        if not on:
            self.power = False  # the relay opens

    def power_sensed(self) -> bool:
        return self.power

    def dpm_read(self, addr: int, n: int) -> list[int]:
        return self.mem[addr:addr + n]

    def dpm_write(self, addr: int, words: list[int]) -> None:
        for i, w in enumerate(words):
            assert 0 <= w <= 0xFFFF
            self.mem[addr + i] = w

    def dpm_sem_request(self, sem: int) -> bool:
        return self.sem_owner is None

    def dpm_sem_release(self, sem: int) -> None:
        pass


def s16(v: int) -> int:
    return v - 0x10000 if v & 0x8000 else v


def sample(sp: SafetyFirmware, hal: Hal, fz_n: float, n: int = 1) -> None:
    for _ in range(n):
        hal.t += 1_000_000
        sp.on_sample(counts_for_force(fz_n))


def test_force_words_saturate_at_full_scale() -> None:
    """A sensor whose scaled reading exceeds the DPM word's range (+-327.67 N, +-32.767 N m)
    publishes +-32767, never a wrapped word; readings inside the range are rounded."""
    from dataclasses import replace

    gains = (80.0, 80.0, 80.0, 8.0, 8.0, 8.0)  # a stiff sensor: 800 N at full scale
    hal = Hal()
    sp = SafetyFirmware(replace(CFG, force_gain=gains, stop_threshold_n=1000.0), hal)
    sp.on_reset()
    counts = (2047, -2048, 100, 2047, -2048, -300)
    hal.t = 1_000_000
    sp.on_sample(counts)
    words = [s16(v) for v in hal.mem[dm.FORCE_FT:dm.FORCE_FT + 6]]
    scale = (dm.FORCE_SCALE_N,) * 3 + (dm.TORQUE_SCALE_NM,) * 3
    want = [max(-32767, min(32767, round(n * LSB_V * g / sc)))
            for n, g, sc in zip(counts, gains, scale, strict=True)]
    assert want[0] == 32767 and want[1] == -32767 and want[3] == 32767 and want[4] == -32767
    assert words == want


def test_force_block_published_with_seq_time_and_scaling() -> None:
    hal = Hal()
    sp = SafetyFirmware(CFG, hal)
    sp.on_reset()
    for k in range(1, 6):
        hal.t = k * 1_000_000 + 123_000
        sp.on_sample((100, -200, 300, 1000, -1000, 5))
        m = hal.mem
        assert m[dm.FORCE_SEQ] == k and m[dm.FORCE_SEQ_END] == k
        assert m[dm.FORCE_T_LO] | m[dm.FORCE_T_HI] << 16 == hal.t // 1000
        assert [s16(v) for v in m[dm.FORCE_RAW:dm.FORCE_RAW + 6]] == [100, -200, 300, 1000,
                                                                         -1000, 5]
        # independent scaling: counts * 10/2048 V * 20 N/V, moments * 2 N m/V
        exp = [100 * LSB_V * 20, -200 * LSB_V * 20, 300 * LSB_V * 20]
        got = [s16(v) * dm.FORCE_SCALE_N for v in m[dm.FORCE_FT:dm.FORCE_FT + 3]]
        assert got == pytest.approx(exp, abs=0.006)
        assert s16(m[dm.FORCE_FT + 3]) * dm.TORQUE_SCALE_NM == pytest.approx(2000 * LSB_V,
                                                                             abs=6e-4)
        assert m[dm.SP_HEARTBEAT] == k
    assert m[dm.SP_STOP_THRESHOLD] * 0.01 == pytest.approx(CFG.stop_threshold_n, abs=0.01)
    # semaphore held by the PC: the block is skipped and counted
    hal.sem_owner = 1
    sample(sp, hal, 0.0)
    assert hal.mem[dm.FORCE_SEQ] == 5 and sp.sem_busy == 1


def test_stop_trips_permit_and_repermits_only_below_threshold() -> None:
    hal = Hal()
    sp = SafetyFirmware(CFG, hal)
    sp.on_reset()
    assert hal.permit is False  # nothing until the first good sample
    sample(sp, hal, 10.0)
    assert hal.permit is True
    hal.power = True  # operator pressed power-on
    sample(sp, hal, CFG.stop_threshold_n + 5)
    assert hal.permit is False and sp.stop and not hal.power
    assert hal.mem[dm.SP_STATUS] & dm.STATUS_STOP
    sample(sp, hal, CFG.stop_threshold_n + 1, n=20)
    assert hal.permit is False
    sample(sp, hal, CFG.stop_threshold_n - 5)
    assert hal.permit is True
    assert sp.stop  # latched until the operator has re-closed the relay
    hal.power = True
    sample(sp, hal, 5.0)
    assert not sp.stop and not hal.mem[dm.SP_STATUS] & dm.STATUS_STOP
    assert [k for k, _ in hal.reports].count("force_stop") == 1


def test_pause_only_with_check_enabled_and_cleared_by_edge() -> None:
    hal = Hal()
    sp = SafetyFirmware(CFG, hal)
    sp.on_reset()
    over = CFG.pause_threshold_default_n + 2  # default threshold: PC wrote 0
    sample(sp, hal, over, n=5)
    assert not sp.pause
    hal.mem[dm.PC_CONTROL] = dm.CONTROL_PAUSE_CHECK
    sample(sp, hal, over)
    assert sp.pause and hal.mem[dm.SP_STATUS] & dm.STATUS_PAUSE
    assert hal.mem[dm.SP_STATUS] & dm.STATUS_PAUSE_CHECK
    sample(sp, hal, 0.0)
    assert sp.pause  # latched
    hal.mem[dm.PC_CONTROL] = dm.CONTROL_PAUSE_CHECK | dm.CONTROL_CLEAR_PAUSE
    sample(sp, hal, 0.0)
    assert not sp.pause
    # PC-written threshold
    hal.mem[dm.PC_PAUSE_THRESHOLD] = round(20.0 / dm.FORCE_SCALE_N)
    hal.mem[dm.PC_CONTROL] = dm.CONTROL_PAUSE_CHECK
    sample(sp, hal, 25.0)
    assert sp.pause
    assert hal.permit is True  # a pause never touches the relay


def test_guard_flag() -> None:
    hal = Hal()
    sp = SafetyFirmware(CFG, hal)
    sp.on_reset()
    hal.mem[dm.PC_GUARD_THRESHOLD] = round(5.0 / dm.FORCE_SCALE_N)
    sample(sp, hal, 8.0)
    assert not sp.guard
    hal.mem[dm.PC_CONTROL] = dm.CONTROL_GUARD_ENABLE
    sample(sp, hal, 8.0)
    assert hal.mem[dm.SP_STATUS] & dm.STATUS_GUARD


def _sync_and_positions(sp: SafetyFirmware, q_primary: list[float]) -> None:
    sp.on_frame(cm.SYNC_ID, b"\x01")
    for node in (1, 2, 3):
        (a0, k0), (a1, k1) = cm.ACC_CHANNELS[node]
        raw = [round(q_primary[cm.AXES.index(a0)] / cm.KIND_SCALE[k0]),
               0 if k1 == "rpm" else round(q_primary[cm.AXES.index(a1)] / cm.KIND_SCALE[k1])]
        m = cm.message(f"ACC{node}_POSITION")
        sp.on_frame(m.frame_id, m.codec.pack(*raw))


def test_encoder_cross_check() -> None:
    hal = Hal()
    sp = SafetyFirmware(CFG, hal)
    sp.on_reset()
    sp.on_frame(0, nmt_frame(cm.NMT_START, 0))
    sample(sp, hal, 0.0)
    q = [0.3, -0.2, -0.05, 0.1, 0.2]
    cpu = CFG.redundant_counts_per_unit
    hal.red = [round(q[i] * cpu[i]) for i in range(5)]
    for _ in range(5):  # within tolerance (compliance-sized offset)
        _sync_and_positions(sp, [v + 0.001 if i != 2 else v for i, v in enumerate(q)])
    assert not sp.mismatch
    enc = cm.message("SP_ENC_A").codec.unpack([d for i, d in hal.sent if i == 0x184][-1])
    assert enc[0] * 1e-6 == pytest.approx(0.3, abs=1e-4)
    hal.red[1] = round(-0.1 * cpu[1])  # redundant theta2 disagrees by 0.1 rad
    _sync_and_positions(sp, q)
    assert not sp.mismatch  # one bad SYNC is tolerated
    _sync_and_positions(sp, q)
    assert sp.mismatch and hal.permit is False
    emcy = [d for i, d in hal.sent if i == 0x84]
    assert len(emcy) == 1
    assert cm.message("SP_EMCY").codec.unpack(emcy[0])[0] == EMCY_ENCODER_MISMATCH
    sp.on_frame(cm.SYNC_ID, b"\x02")  # the next SYNC's status PDO carries it
    st = cm.message("SP_STATUS").codec.unpack([d for i, d in hal.sent if i == 0x384][-1])
    assert st[5] == 1  # encoder_mismatch bit


def test_pc_watchdog_drops_permit() -> None:
    hal = Hal()
    sp = SafetyFirmware(CFG, hal)
    sp.on_reset()
    sample(sp, hal, 0.0, n=500)  # PC has not started: watchdog not armed
    assert hal.permit is True
    hal.mem[dm.PC_HEARTBEAT] = 1
    sample(sp, hal, 0.0, n=100)
    assert hal.permit is True
    sample(sp, hal, 0.0, n=150)
    assert hal.permit is False and sp.pc_watchdog_expired
    hal.mem[dm.PC_HEARTBEAT] = 2
    sample(sp, hal, 0.0)
    assert hal.permit is True


def test_stop_threshold_default_is_paper_context() -> None:
    assert CFG.stop_threshold_n == pytest.approx(20 * 4.4482216, rel=1e-6)
    assert CFG.stop_threshold_n > CFG.pause_threshold_default_n > 8 * 4.448
    assert math.isfinite(CFG.enc_tolerance[2])


def test_stop_flag_and_permit_agree_at_the_threshold() -> None:
    # A threshold the 12-bit chain hits exactly: 1000 counts * 10/2048 V * 20 N/V.
    th = 1000 * (10.0 / 2048) * 20.0
    cfg = SafetyConfig(stop_threshold_n=th)
    for n, stop in ((999, False), (1000, True)):
        hal = Hal()
        sp = SafetyFirmware(cfg, hal)
        sp.on_reset()
        hal.t += 1_000_000
        sp.on_sample((0, 0, 0, 0, 0, 0))
        hal.power = True
        hal.t += 1_000_000
        sp.on_sample((0, 0, n, 0, 0, 0))
        assert sp.stop is stop and hal.permit is (not stop)
        assert bool(hal.mem[dm.SP_STATUS] & dm.STATUS_STOP) is stop
        assert bool(hal.mem[dm.SP_STATUS] & dm.STATUS_PERMIT) is (not stop)
        assert ("force_stop" in [k for k, _ in hal.reports]) is stop


class WeldedHal(Hal):
    """The relay contact is welded: dropping the permit does not cut the power."""

    def set_relay_permit(self, on: bool) -> None:
        self.permit = on


def test_stop_persists_while_a_welded_relay_keeps_power_on() -> None:
    hal = WeldedHal()
    sp = SafetyFirmware(CFG, hal)
    sp.on_reset()
    sample(sp, hal, 0.0)
    hal.power = True
    sample(sp, hal, CFG.stop_threshold_n + 10, n=30)
    assert sp.stop and hal.permit is False and hal.power  # the relay did not open
    assert hal.mem[dm.SP_STATUS] & dm.STATUS_STOP  # the PC sees STOP
    assert "relay_not_open" not in [k for k, _ in hal.reports]  # 30 ms: still opening
    sample(sp, hal, CFG.stop_threshold_n + 10, n=30)
    assert [k for k, _ in hal.reports].count("relay_not_open") == 1
    # Force gone, but power was never off: the stop stays, the PC keeps seeing STOP.
    sample(sp, hal, 5.0, n=50)
    assert sp.stop and hal.mem[dm.SP_STATUS] & dm.STATUS_STOP
    assert hal.permit is True  # the permit only follows the force
    # Power really cut (relay repaired, rail off), then re-closed by the operator.
    hal.power = False
    sample(sp, hal, 5.0)
    assert sp.stop
    hal.power = True
    sample(sp, hal, 5.0)
    assert not sp.stop and not hal.mem[dm.SP_STATUS] & dm.STATUS_STOP
    assert [k for k, _ in hal.reports].count("relay_not_open") == 1
    assert [k for k, _ in hal.reports].count("force_stop") == 1


def test_status_pdo_force_magnitude_in_the_matrix_fixed_point() -> None:
    hal = Hal()
    sp = SafetyFirmware(CFG, hal)
    sp.on_reset()
    sp.on_frame(0, nmt_frame(cm.NMT_START, 0))
    m = cm.message("SP_STATUS")
    scale = {s.name: s.scale for s in m.signals}["force_mag"]
    for fz in (0.0, 12.3, -30.0, 60.0):
        sample(sp, hal, fz)
        sp.on_frame(cm.SYNC_ID, b"\x01")
        st = dict(zip(m.codec.names, m.codec.unpack([d for i, d in hal.sent
                                                      if i == m.frame_id][-1]), strict=True))
        # |F| as sensed (A/D quantisation: 20 N/V * 10 V / 2048) within half a bus unit
        mag = abs(round(fz / 20.0 / LSB_V) * LSB_V * 20.0)
        assert st["force_mag"] * scale == pytest.approx(mag, abs=scale / 2 + 1e-9)
