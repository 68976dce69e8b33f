"""The Safety Processor's EMCY through the node's generic EMCY producer (CiA 301): one EMCY
per latched trip (two trips with the same code and axis are two conditions), EMCY 0x0000
(error reset) on each release with the register that remains, 0x1001 / 0x1003 read by SDO.

The SP's frames are decoded by the `canopen` library's EMCY consumer and by a CiA 301 decoder
written here (EMCY: code u16, register u8, then the matrix's axis u8 and detail i32; SDO
expedited upload), never by the firmware's own codecs."""

from __future__ import annotations

import struct

import canopen.emcy
from test_fw_safety import Hal, counts_for_force, sample
from test_fw_sp_monitors import _started, _tick

from firmware import canmatrix as cm
from firmware.canopen import heartbeat_frame
from firmware.safety import (
    EMCY_ENCODER_MISMATCH,
    EMCY_FORCE_STOP,
    EMCY_HEARTBEAT_LOST,
    SafetyConfig,
    SafetyFirmware,
)

EMCY_SP = 0x80 + cm.NODE_SP  # CiA 301 COB-ID EMCY: 0x80 + node id
SDO_RX, SDO_TX = 0x600 + cm.NODE_SP, 0x580 + cm.NODE_SP
Q = [0.0] * 5


def _emcys(hal: Hal, since: int = 0) -> list[tuple[int, int, int, int]]:
    """(code, register, axis, detail) of every SP EMCY sent after ``hal.sent[since:]``."""
    out = []
    for can_id, data in hal.sent[since:]:
        if can_id == EMCY_SP:
            assert len(data) == 8
            code, reg, axis, detail = struct.unpack("<HBBi", bytes(data))
            out.append((code, reg, axis, detail))
    return out


def _sdo_read(sp: SafetyFirmware, hal: Hal, index: int, sub: int) -> int:
    """CiA 301 expedited upload: request 0x40, answer 0x4n with n = 4 - size (size bit)."""
    n = len(hal.sent)
    sp.on_frame(SDO_RX, struct.pack("<BHB4x", 0x40, index, sub))
    [resp] = [d for i, d in hal.sent[n:] if i == SDO_TX]
    cmd = resp[0]
    assert cmd & 0xE0 == 0x40 and cmd & 0x03 == 0x03, f"not an expedited answer: {resp!r}"
    size = 4 - (cmd >> 2 & 0x03)
    assert struct.unpack("<H", bytes(resp[1:3]))[0] == index and resp[3] == sub
    return int.from_bytes(bytes(resp[4:4 + size]), "little")


def _consumer(hal: Hal) -> canopen.emcy.EmcyConsumer:
    c = canopen.emcy.EmcyConsumer()
    for k, (can_id, data) in enumerate(hal.sent):
        if can_id == EMCY_SP:
            c.on_emcy(can_id, bytes(data), float(k))
    return c


def test_two_silent_accs_are_two_emcys_and_each_release_an_error_reset() -> None:
    sp, hal = _started()
    for _ in range(3):
        _tick(sp, hal, Q)
    assert _emcys(hal) == [] and _sdo_read(sp, hal, 0x1001, 0) == 0
    for _ in range(SafetyConfig().acc_silent_syncs + 2):  # ACC2 and ACC3 silent, power off
        _tick(sp, hal, Q, nodes=(1,))
    # the same code and axis (0xFF20, no axis) for both: two conditions, two EMCYs
    assert _emcys(hal) == [(EMCY_ENCODER_MISMATCH, 0x81, 0xFF, 2),
                           (EMCY_ENCODER_MISMATCH, 0x81, 0xFF, 3)]
    assert _sdo_read(sp, hal, 0x1001, 0) == 0x81  # generic + manufacturer specific
    assert [_sdo_read(sp, hal, 0x1003, s) for s in (0, 1, 2, 3)] == [
        2, EMCY_ENCODER_MISMATCH, EMCY_ENCODER_MISMATCH, 0]

    # ACC3 reports again: its trip is released (power off); ACC2's stays active
    n = len(hal.sent)
    for _ in range(3):
        _tick(sp, hal, Q, nodes=(1, 3))
    assert _emcys(hal, n) == [(0x0000, 0x81, 0xFF, 0)]  # reset, register still set
    assert _sdo_read(sp, hal, 0x1001, 0) == 0x81 and sp.mismatch
    # ACC2 too: the last condition is gone, EMCY 0x0000 with register 0
    n = len(hal.sent)
    for _ in range(3):
        _tick(sp, hal, Q)
    assert _emcys(hal, n) == [(0x0000, 0x00, 0xFF, 0)]
    assert _sdo_read(sp, hal, 0x1001, 0) == 0 and not sp.mismatch
    # the history keeps both errors (0x1003 is a log, cleared only by writing 0 to sub 0)
    assert _sdo_read(sp, hal, 0x1003, 0) == 2

    c = _consumer(hal)  # the canopen library's reading of the same frames
    assert [(e.code, e.register) for e in c.log] == [
        (EMCY_ENCODER_MISMATCH, 0x81), (EMCY_ENCODER_MISMATCH, 0x81), (0, 0x81), (0, 0)]
    assert [e.data[0] for e in c.log[:2]] == [0xFF, 0xFF]  # axis byte: none
    assert [int.from_bytes(e.data[1:5], "little") for e in c.log[:2]] == [2, 3]
    assert c.active == [] and c.log[-1].get_desc() == "Error Reset / No Error"


def test_different_trips_each_send_their_emcy_and_reset() -> None:
    """A lost ACC heartbeat and a silent ACC at the same time, then both released."""
    cfg = SafetyConfig()
    sp, hal = _started(cfg)
    for node in (1, 2, 3):
        sp.on_frame(cm.HEARTBEAT_BASE + node, heartbeat_frame(cm.STATE_OPERATIONAL))
    _tick(sp, hal, Q)
    t0 = hal.t
    while hal.t - t0 <= cfg.acc_heartbeat_timeout_ns + 18_200_000:
        _tick(sp, hal, Q, nodes=(1, 3))  # ACC2: no PDOs, no heartbeat
        for node in (1, 3):
            sp.on_frame(cm.HEARTBEAT_BASE + node, heartbeat_frame(cm.STATE_OPERATIONAL))
    assert [(c, a, d) for c, _r, a, d in _emcys(hal)] == [
        (EMCY_ENCODER_MISMATCH, 0xFF, 2), (EMCY_HEARTBEAT_LOST, 0xFF, 2)]
    assert [_sdo_read(sp, hal, 0x1003, s) for s in (0, 1, 2)] == [
        2, EMCY_HEARTBEAT_LOST, EMCY_ENCODER_MISMATCH]  # newest first
    # ACC2 is back: PDOs and heartbeat, power off: both trips released in one sample
    n = len(hal.sent)
    for _ in range(3):
        sp.on_frame(cm.HEARTBEAT_BASE + 2, heartbeat_frame(cm.STATE_OPERATIONAL))
        _tick(sp, hal, Q)
    assert _emcys(hal, n) == [(0x0000, 0x81, 0xFF, 0), (0x0000, 0x00, 0xFF, 0)]
    assert _sdo_read(sp, hal, 0x1001, 0) == 0 and hal.permit is True


def test_force_stop_emcy_and_its_reset_when_the_stop_clears() -> None:
    cfg = SafetyConfig()
    hal = Hal()
    sp = SafetyFirmware(cfg, hal)
    sp.on_reset()
    sp.on_frame(0, bytes([0x01, 0x00]))  # NMT Start, all nodes
    sample(sp, hal, 0.0)
    hal.power = True
    over = cfg.stop_threshold_n + 5.0
    sample(sp, hal, over, n=3)  # one EMCY for the whole stop
    [(code, reg, axis, detail)] = _emcys(hal)
    assert (code, reg, axis) == (EMCY_FORCE_STOP, 0x81, 0xFF)
    measured_n = counts_for_force(over)[2] * 10.0 / 2048 * 20.0  # A/D: 10 V / 2^11, 20 N/V
    assert detail == round(measured_n / 0.01)  # 0.01 N per bit
    assert _sdo_read(sp, hal, 0x1001, 0) == 0x81
    sample(sp, hal, 0.0, n=3)  # below the threshold; the relay opened (power off)
    assert _emcys(hal)[1:] == [] and sp.stop
    hal.power = True  # the operator re-closes the relay: the stop clears
    sp.on_sample(counts_for_force(0.0))
    assert not sp.stop and _emcys(hal)[1:] == [(0x0000, 0x00, 0xFF, 0)]
    assert _sdo_read(sp, hal, 0x1001, 0) == 0
