"""Safety Processor monitors besides the force thresholds: latched trips, per-axis windows,
ACC heartbeat consumers and the SYNC watchdog (fake HAL, no SimPy)."""

from __future__ import annotations

from test_fw_safety import Hal, sample

from firmware import canmatrix as cm
from firmware.canopen import heartbeat_frame, nmt_frame
from firmware.safety import (
    EMCY_ENCODER_MISMATCH,
    EMCY_HEARTBEAT_LOST,
    EMCY_SYNC_LOST,
    SafetyConfig,
    SafetyFirmware,
)

CFG = SafetyConfig()
SYNC_NS = 18_200_000
EMCY_SP = cm.EMCY_BASE + cm.NODE_SP


def _started(cfg: SafetyConfig = CFG) -> tuple[SafetyFirmware, Hal]:
    hal = Hal()
    sp = SafetyFirmware(cfg, hal)
    sp.on_reset()
    sp.on_frame(0, nmt_frame(cm.NMT_START, 0))
    sample(sp, hal, 0.0)
    return sp, hal


def _emcy_codes(hal: Hal) -> list[int]:
    return [cm.message("SP_EMCY").codec.unpack(d)[0] for i, d in hal.sent if i == EMCY_SP]


def _tick(sp: SafetyFirmware, hal: Hal, q: list[float], nodes=(1, 2, 3)) -> None:
    """One SYNC period: SYNC, the given ACCs' position reports, 18 A/D samples."""
    sp.on_frame(cm.SYNC_ID, b"\x01")
    for node in nodes:
        (a0, k0), (a1, k1) = cm.ACC_CHANNELS[node]
        raw = [round(q[cm.AXES.index(a0)] / cm.KIND_SCALE[k0]),
               0 if k1 == "rpm" else round(q[cm.AXES.index(a1)] / cm.KIND_SCALE[k1])]
        m = cm.message(f"ACC{node}_POSITION")
        sp.on_frame(m.frame_id, m.codec.pack(*raw))
    for _ in range(18):
        hal.t += SYNC_NS // 18
        sp.on_sample((0,) * 6)


def test_a_silent_acc_stays_latched_while_the_others_report_well() -> None:
    """Issue 14: one EMCY FF20, the permit drops once and does not toggle back."""
    sp, hal = _started()
    q = [0.0] * 5
    for _ in range(3):
        _tick(sp, hal, q)
    permits = []
    orig = hal.set_relay_permit
    hal.set_relay_permit = lambda on: (permits.append(on), orig(on))
    for _ in range(80):  # ~1.5 s with ACC2 silent, ACC1 and ACC3 fine, power off
        _tick(sp, hal, q, nodes=(1, 3))
    assert _emcy_codes(hal) == [EMCY_ENCODER_MISMATCH]
    assert permits == [False] and sp.mismatch
    assert [k for k, _ in hal.reports].count("ACC2_silent") == 1
    # ACC2 reports again: clean on every axis for its window, power off -> released.
    for _ in range(3):
        _tick(sp, hal, q)
    assert not sp.mismatch and hal.permit is True
    assert "ACC2_silent_cleared" in [k for k, _ in hal.reports]


def test_a_trip_is_not_released_while_the_power_is_on() -> None:
    """A welded relay keeps the rail live: the cross-check trip stays latched."""
    sp, hal = _started()
    q = [0.2, 0.1, -0.05, 0.0, 0.0]
    cpu = CFG.redundant_counts_per_unit
    hal.red = [round(v * c) for v, c in zip(q, cpu, strict=True)]
    hal.set_relay_permit = lambda on: setattr(hal, "permit", on)  # welded: power stays
    hal.power = True
    bad = list(q)
    bad[0] += 2 * CFG.enc_tolerance[0]
    for _ in range(CFG.enc_window_syncs[0]):
        _tick(sp, hal, bad)
    assert sp.mismatch and hal.permit is False
    for _ in range(10):
        _tick(sp, hal, q)
    assert sp.mismatch and hal.permit is False
    hal.power = False
    _tick(sp, hal, q)
    assert not sp.mismatch and hal.permit is True


def test_persistence_window_is_per_axis() -> None:
    cfg = SafetyConfig(enc_window_syncs=(1, 4, 1, 1, 1))
    sp, hal = _started(cfg)
    q = [0.0] * 5
    bad = list(q)
    bad[1] = 2 * cfg.enc_tolerance[1]
    for k in range(4):
        assert not sp.mismatch, k
        _tick(sp, hal, bad)
    assert sp.mismatch
    sp, hal = _started(cfg)
    bad = list(q)
    bad[0] = 2 * cfg.enc_tolerance[0]
    _tick(sp, hal, bad)
    assert sp.mismatch  # theta1's window is one SYNC
    # an offset inside the distance never trips, however long
    sp, hal = _started(cfg)
    ok = [0.9 * t for t in cfg.enc_tolerance]
    for _ in range(50):
        _tick(sp, hal, ok)
    assert not sp.mismatch


def test_lost_acc_heartbeat_trips_the_relay() -> None:
    sp, hal = _started()
    for node in (1, 2, 3):
        sp.on_frame(cm.HEARTBEAT_BASE + node, heartbeat_frame(cm.STATE_OPERATIONAL))
    q = [0.0] * 5
    t0 = hal.t
    while hal.t - t0 < CFG.acc_heartbeat_timeout_ns - SYNC_NS:
        _tick(sp, hal, q)
        for node in (1, 2):  # ACC3 stopped its heartbeat (its PDOs still come)
            sp.on_frame(cm.HEARTBEAT_BASE + node, heartbeat_frame(cm.STATE_OPERATIONAL))
    assert hal.permit is True
    for _ in range(3):
        _tick(sp, hal, q)
    assert hal.permit is False
    assert _emcy_codes(hal) == [EMCY_HEARTBEAT_LOST]
    assert [d for k, d in hal.reports if k == "ACC3_heartbeat"][0]["node"] == 3


def test_lost_sync_trips_the_relay_within_its_timeout() -> None:
    sp, hal = _started()
    q = [0.0] * 5
    _tick(sp, hal, q)
    t_last = hal.t - 18 * (SYNC_NS // 18)  # the SYNC of that period
    while hal.permit:
        hal.t += 1_000_000
        sp.on_sample((0,) * 6)
    assert CFG.sync_timeout_ns < hal.t - t_last <= CFG.sync_timeout_ns + 1_000_000
    assert _emcy_codes(hal) == [EMCY_SYNC_LOST]


def test_sync_watchdog_is_not_armed_before_operational() -> None:
    hal = Hal()
    sp = SafetyFirmware(CFG, hal)
    sp.on_reset()
    sp.on_frame(cm.SYNC_ID, b"\x01")  # pre-operational: not armed
    sample(sp, hal, 0.0, n=500)
    assert hal.permit is True


def test_cross_check_distance_covers_the_joint_compliance_at_full_torque() -> None:
    """Independent of the SP: the default plant's joints at the amplifier current limit."""
    from plant.config import PlantConfig

    for j, tol in zip(PlantConfig().joints, CFG.enc_tolerance, strict=True):
        full = j.current_limit_a * j.torque_constant_nm_per_a / j.transmission
        quant = 1.0 / j.motor_counts_per_unit + 1.0 / j.output_counts_per_unit
        assert full / j.stiffness + quant < tol, j.name
