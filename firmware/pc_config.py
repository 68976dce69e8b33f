"""The PC's configuration (`PcConfig`), apart from its firmware (`firmware.pc`, which
re-exports it): mypyc compiles the firmware, and a compiled dataclass keeps only erased
annotations (`tuple`, not `tuple[float, ...]`), which the harness's configuration tree reads
to convert `--set` values (harness/config.py)."""

from __future__ import annotations

from dataclasses import dataclass, field

from firmware import canmatrix as cm
from firmware import kinematics as kin
from firmware.canopen import DEFAULT_HEARTBEAT_PERIOD_NS
from firmware.forcemodel import ForceConfig
from firmware.recovery import RecoveryConfig


@dataclass(frozen=True)
class PcConfig:
    """The PC's real-time loop and its nominal robot model."""

    node_id: int = cm.NODE_PC
    period_ns: int = 18_200_000
    acc_nodes: tuple[int, ...] = (cm.NODE_ACC1, cm.NODE_ACC2, cm.NODE_ACC3)
    sp_node: int = cm.NODE_SP
    kin: kin.KinematicParams = field(default_factory=kin.KinematicParams)
    joint_limits: tuple[tuple[float, float], ...] = (
        (-2.3, 2.3), (-2.6, 2.6), (-0.30, 0.05), (-3.0, 3.0), (-1.6, 1.6))
    joint_v_max: tuple[float, ...] = (0.5, 0.6, 0.05, 1.0, 1.0)  # rad/s, m/s
    joint_a_max: tuple[float, ...] = (1.0, 1.2, 0.2, 2.0, 2.0)  # rad/s^2, m/s^2
    lin_v_max_m_s: float = 0.1
    lin_a_max_m_s2: float = 0.1
    ang_v_max_rad_s: float = 0.5
    ang_a_max_rad_s2: float = 1.0
    pause_threshold_n: float = 44.5
    pause_check: bool = True
    use_semaphore: bool = True
    sem_retries: int = 64
    stale_ticks_fault: int = 3  # consecutive ticks without a new force block
    boot_timeout_ns: int = 2_000_000_000
    consumer_timeout_ns: int = 300_000_000
    heartbeat_period_ns: int = DEFAULT_HEARTBEAT_PERIOD_NS
    max_commands_per_tick: int = 4
    path_check_points: int = 64
    control_resend_ticks: int = 5  # resend ACCn_CONTROL while status disagrees this long
    recovery: RecoveryConfig = field(default_factory=RecoveryConfig)
    force: ForceConfig = field(default_factory=ForceConfig)
    tool_name: str = "ball_probe"  # the tool mounted at boot (kin.tool_offset_m is its nominal)
