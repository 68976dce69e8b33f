"""The Safety Processor's configuration (`SafetyConfig`), apart from its firmware
(`firmware.safety`, which re-exports it): mypyc compiles the firmware, and a compiled dataclass
keeps only erased annotations (`tuple`, not `tuple[float, ...]`), which the harness's
configuration tree reads to convert `--set` values (harness/config.py)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from firmware import canmatrix as cm
from firmware.canopen import DEFAULT_HEARTBEAT_PERIOD_NS

LBF_N = 4.4482216152605  # newtons per pound-force


@dataclass(frozen=True)
class SafetyConfig:
    """Safety Processor configuration.

    Force chain per channel (Fx Fy Fz Mx My Mz): volts = counts * ad_range_v / 2**(ad_bits-1),
    value = (volts - offset_v) * gain (N/V for forces, N m/V for moments).

    Thresholds (the paper gives no numbers; chosen from its context): guiding forces are up to
    about 8 lbf (35.6 N, section 4.2), so the default pause threshold is 10 lbf (44.5 N) and
    the stop threshold, "higher than the pause threshold", 20 lbf (89.0 N).  Both act on the
    magnitude of the force vector (Fx, Fy, Fz).
    """

    node_id: int = cm.NODE_SP
    ad_bits: int = 12
    ad_range_v: float = 10.0  # bipolar: +-ad_range_v
    force_gain: tuple[float, ...] = (20.0, 20.0, 20.0, 2.0, 2.0, 2.0)  # plant: 0.05 V/N, 0.5 V/N m
    force_offset_v: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    stop_threshold_n: float = 20.0 * LBF_N
    pause_threshold_default_n: float = 10.0 * LBF_N
    redundant_counts_per_unit: tuple[float, ...] = (4 * 2000 * 10 / (2 * math.pi),) * 2 + (
        4 * 2000 / 0.005,) + (4 * 2000 * 10 / (2 * math.pi),) * 2
    # Cross-check distance per axis (rad, rad, m, rad, rad): the joint compliance at the
    # amplifier's full torque (2.0, 1.9 mrad, 0.94 mm, 5.0, 6.7 mrad with the default joints)
    # plus both encoders' quantisation, with margin (docs/safety.md derives them).
    enc_tolerance: tuple[float, ...] = (0.005, 0.005, 0.001, 0.01, 0.01)
    # Persistence window per axis: consecutive SYNCs out of tolerance before the trip.
    enc_window_syncs: tuple[int, ...] = (2, 2, 2, 2, 2)
    mismatch_trips_relay: bool = True
    acc_silent_syncs: int = 3  # SYNCs without an ACC position report: that ACC is silent
    acc_heartbeat_timeout_ns: int = 300_000_000  # ACC heartbeat consumer (3 periods); 0 = off
    sync_timeout_ns: int = 60_000_000  # SYNC must arrive this often once operational; 0 = off
    pc_watchdog_ns: int = 200_000_000  # PC_HEARTBEAT must change this often; 0 = off
    pc_watchdog_trips_relay: bool = True
    # Power still sensed this long after a stop dropped the permit: the relay did not open
    # (welded contact); reported once.  The relay's own opening time is about 8 ms.
    relay_open_timeout_ns: int = 50_000_000
    heartbeat_period_ns: int = DEFAULT_HEARTBEAT_PERIOD_NS

    def __post_init__(self) -> None:
        if len(self.force_gain) != 6 or len(self.force_offset_v) != 6:
            raise ValueError("force_gain and force_offset_v need 6 channels")
        if (len(self.redundant_counts_per_unit) != 5 or len(self.enc_tolerance) != 5
                or len(self.enc_window_syncs) != 5):
            raise ValueError("redundant_counts_per_unit, enc_tolerance and enc_window_syncs "
                             "need 5 axes")
        if min(self.enc_window_syncs) < 1 or self.acc_silent_syncs < 1:
            raise ValueError("enc_window_syncs and acc_silent_syncs must be >= 1")
        if self.stop_threshold_n <= self.pause_threshold_default_n:
            raise ValueError("stop_threshold_n: must be higher than pause_threshold_default_n")
