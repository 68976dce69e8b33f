"""The PC's force input: the SP's force block read from the DPM, compensated, and the
force thresholds the PC writes back to the SP.

Every RT tick `_read_force` takes the DPM's force semaphore (when configured), reads the block
with its leading and trailing sequence words, the SP's status and the stop threshold, and
keeps it only when both sequence words agree and differ from the last block's: a torn, busy
or repeated block leaves the last good wrench and counts as a stale tick (the supervisor
faults after `stale_ticks_fault`).  The raw wrench is then compensated for the bias and the
tool's weight (firmware.forcemodel) at the sensor's nominal rotation.

`PcForceInput` is a mixin of `firmware.pc.PcFirmware`: the verbs see these attributes and
methods on their `VerbContext` (firmware.verbs) as on the PC itself.
"""

from __future__ import annotations

import math
from typing import Any

from firmware import dpm_map as dm
from firmware import kinematics as kin
from firmware.forcemodel import ForceModel, to_base

_READ_LEN = dm.SP_HEARTBEAT + 1  # force block, trailing seq, SP status, stop threshold, hb


def force_word(force_n: float) -> int:
    """A force threshold as the DPM's unsigned 16-bit word (FORCE_SCALE_N per count)."""
    return max(0, min(0xFFFF, round(force_n / dm.FORCE_SCALE_N)))


class PcForceInput:
    """Force block reading, compensation and the pause/guard thresholds (mixin of PcFirmware)."""

    # Provided by PcFirmware (its configuration, HAL, state and the measured joints).
    cfg: Any
    hal: Any
    kin: kin.KinematicParams
    q_meas: tuple[float, ...]
    state: str
    servo_on: bool
    force_model: ForceModel
    force_n: tuple[float, ...]
    force_mag_n: float
    force_seq: int | None
    force_fresh: bool
    wrench_n: tuple[float, ...]
    force_base_n: tuple[float, ...]
    sp_status: int
    stale_ticks: int
    stale_count: int
    torn_count: int
    sem_busy_count: int
    pause_threshold_n: float
    last_refusal: str
    _pc_control: int
    _clear_pause_pending: bool
    _pause_reported: bool

    def set_pause_threshold(self, force_n: float, check: bool) -> None:
        raw = force_word(force_n)
        self.pause_threshold_n = force_n
        self.hal.dpm_write(dm.PC_PAUSE_THRESHOLD, [raw])
        if check:
            self._pc_control |= dm.CONTROL_PAUSE_CHECK
        else:
            self._pc_control &= ~dm.CONTROL_PAUSE_CHECK
        self.hal.report("pause_threshold", force_n=force_n, check=check)

    def set_guard_threshold(self, force_n: float) -> None:
        """Arm (force_n > 0) or disarm (0) the SP's guarded-move flag, SP_STATUS bit 4: the
        SP sets it while the magnitude of its (uncompensated) force exceeds force_n."""
        raw = force_word(force_n)
        self.hal.dpm_write(dm.PC_GUARD_THRESHOLD, [raw])
        if raw:
            self._pc_control |= dm.CONTROL_GUARD_ENABLE
        else:
            self._pc_control &= ~dm.CONTROL_GUARD_ENABLE

    def set_force_model(self, model: ForceModel) -> None:
        """Use a new bias / tool model from now on (this tick's wrench recomputed)."""
        self.force_model = model
        self._compensate_force()

    def clear_pause(self, keep_state: bool = False) -> bool:
        """Clear the SP's pause flag; refused (False, `last_refusal`) while the pause check is
        on and the measured force is still above the pause threshold, as the SP would only
        pause again.  `keep_state`: stay 'paused' (the automatic back-off clears the flag
        before the operator chooses a recovery)."""
        if self._pc_control & dm.CONTROL_PAUSE_CHECK and self.force_mag_n > self.pause_threshold_n:
            self.last_refusal = (f"force {self.force_mag_n:.1f} N above the pause threshold "
                                 f"{self.pause_threshold_n:.1f} N with the check on")
            self.hal.report("clear_pause_refused", reason=self.last_refusal)
            return False
        self._clear_pause_pending = True
        self._pause_reported = False
        if self.state == "paused" and not keep_state:
            self.state = "servo" if self.servo_on else "idle"
        self.hal.report("pause_cleared")
        return True

    def _read_force(self) -> None:
        hal = self.hal
        self.force_fresh = False
        if self.cfg.use_semaphore:
            for _ in range(self.cfg.sem_retries):
                if hal.dpm_sem_request(dm.SEM_FORCE):
                    break
            else:
                self.sem_busy_count += 1
                self.stale_ticks += 1  # no new good block this tick
                return
            w = hal.dpm_read(dm.FORCE_SEQ, _READ_LEN)
            hal.dpm_sem_release(dm.SEM_FORCE)
        else:
            w = hal.dpm_read(dm.FORCE_SEQ, _READ_LEN)
        self.sp_status = w[dm.SP_STATUS]
        seq, seq_end = w[dm.FORCE_SEQ], w[dm.FORCE_SEQ_END]
        if seq != seq_end:
            # The SP was writing while we read (possible only without the semaphore):
            # keep the last good block, but a tick without a new good block is stale.
            self.torn_count += 1
            self.stale_ticks += 1
            hal.report("torn_read", seq=seq, seq_end=seq_end, count=self.torn_count)
            return
        if seq == self.force_seq:
            self.stale_ticks += 1
            self.stale_count += 1
            return
        self.stale_ticks = 0
        self.force_seq = seq
        f = [v - 0x10000 if v & 0x8000 else v for v in w[dm.FORCE_FT:dm.FORCE_FT + 6]]
        self.force_n = tuple([v * dm.FORCE_SCALE_N for v in f[:3]]
                             + [v * dm.TORQUE_SCALE_NM for v in f[3:]])
        fx, fy, fz = self.force_n[:3]
        self.force_mag_n = math.sqrt(fx * fx + fy * fy + fz * fz)
        self.force_fresh = True
        self._compensate_force()

    def _compensate_force(self) -> None:
        """Bias and tool gravity off the raw wrench, at the sensor's nominal rotation."""
        r = kin.fk_rotation(self.q_meas, self.kin)
        self.wrench_n = self.force_model.compensate(self.force_n, r)
        self.force_base_n = to_base(r, self.wrench_n)
