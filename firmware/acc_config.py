"""Configuration of the Axis Control Card firmware: its two channels and the card.

Everything in output-shaft units (rad or m; rpm for the spindle).  The gains come from pole
placement on the nominal rigid inertia (`AccChannelConfig.gains`, see `firmware.acc`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from firmware import canmatrix as cm
from firmware.canopen import DEFAULT_HEARTBEAT_PERIOD_NS


@dataclass(frozen=True)
class AccChannelConfig:
    """One servo channel, everything in output-shaft units (rad or m; rpm for the spindle).

    counts_per_unit   motor-encoder counts per output unit (gear ratio included); for an
                      'rpm' channel, counts per spindle revolution (0: no encoder)
    torque_per_volt   output torque [N m/V] or force [N/V] per DAC volt; for 'rpm', rpm/V
    inertia           nominal inertia [kg m^2] or mass [kg] seen at the output
    gravity_load      torque/force the actuator must supply along +axis to hold still (Z: m g)
    friction_ff       Coulomb friction feed-forward [N m or N]: added in the direction of the
                      reference velocity (docs/firmware.md, "Friction feed-forward")
    friction_ff_vel   reference speed [unit/s] at which the feed-forward is whole; below it
                      it ramps linearly through zero, so a reference at rest gets none
    """

    name: str
    kind: str
    counts_per_unit: float
    torque_per_volt: float
    inertia: float = 1.0
    gravity_load: float = 0.0
    limit_min: float = -math.inf
    limit_max: float = math.inf
    ferr_limit: float = 0.01
    v_max: float = 1.0
    bandwidth_hz: float = 10.0
    damping: float = 1.0
    integral_pole_ratio: float = 1.0  # a: real pole at -a w for the integrator
    vel_filter_hz: float = 200.0
    friction_ff: float = 0.0
    friction_ff_vel: float = 1e-6

    def __post_init__(self) -> None:
        if self.friction_ff < 0 or not self.friction_ff_vel > 0:
            raise ValueError(f"{self.name}: friction_ff >= 0 and friction_ff_vel > 0")
        if self.kind not in ("rot", "lin", "rpm"):
            raise ValueError(f"{self.name}: kind must be rot, lin or rpm")
        if self.kind != "rpm" and (self.counts_per_unit <= 0 or self.inertia <= 0
                                   or self.torque_per_volt <= 0):
            raise ValueError(f"{self.name}: counts_per_unit, inertia, torque_per_volt > 0")

    def gains(self) -> tuple[float, float, float]:
        """(Kp, Ki, Kd) in torque per unit, per unit*s, per unit/s."""
        w = 2.0 * math.pi * self.bandwidth_hz
        a, z, j = self.integral_pole_ratio, self.damping, self.inertia
        return (j * (1.0 + 2.0 * z * a) * w * w, j * a * w ** 3, j * (2.0 * z + a) * w)


def _default_channels(node_id: int) -> tuple[AccChannelConfig, AccChannelConfig]:
    # Drawing-like placeholders; the harness passes the plant's nominal numbers instead.
    rot_cpu = 4 * 2000 * 100 / (2 * math.pi)  # 2000-line encoder, x4, 100:1 gear
    table = {
        "theta1": dict(counts_per_unit=rot_cpu, torque_per_volt=20.0, inertia=3.0,
                       limit_min=-2.3, limit_max=2.3, ferr_limit=0.02, v_max=1.5),
        "theta2": dict(counts_per_unit=rot_cpu, torque_per_volt=10.0, inertia=1.0,
                       limit_min=-2.6, limit_max=2.6, ferr_limit=0.02, v_max=2.0),
        "z": dict(counts_per_unit=4 * 2000 / 0.005, torque_per_volt=100.0, inertia=15.0,
                  gravity_load=15.0 * 9.81, limit_min=-0.30, limit_max=0.05, ferr_limit=0.003,
                  v_max=0.2),
        "roll": dict(counts_per_unit=rot_cpu, torque_per_volt=2.0, inertia=0.05,
                     limit_min=-3.0, limit_max=3.0, ferr_limit=0.03, v_max=3.0),
        "pitch": dict(counts_per_unit=rot_cpu, torque_per_volt=2.0, inertia=0.05,
                      limit_min=-1.6, limit_max=1.6, ferr_limit=0.03, v_max=3.0),
        "spindle": dict(counts_per_unit=0.0, torque_per_volt=3000.0),
    }
    chans = []
    for name, kind in cm.ACC_CHANNELS[node_id]:
        chans.append(AccChannelConfig(name, kind, **table[name]))
    return chans[0], chans[1]


@dataclass(frozen=True)
class AccConfig:
    """One Axis Control Card."""

    node_id: int
    channels: tuple[AccChannelConfig, AccChannelConfig] = field(default=None)  # type: ignore
    servo_period_ns: int = 1_000_000
    pc_period_ns: int = 18_200_000
    extrapolate_max_ns: int = 9_100_000  # keep the slope this long past a missing set-point
    heartbeat_period_ns: int = DEFAULT_HEARTBEAT_PERIOD_NS
    dac_volts: float = 10.0
    dac_bits: int = 16
    overspeed_factor: float = 1.5
    accel_feedforward: bool = True

    def __post_init__(self) -> None:
        if self.node_id not in cm.ACC_CHANNELS:
            raise ValueError(f"ACC node id must be one of {sorted(cm.ACC_CHANNELS)}")
        if self.channels is None:
            object.__setattr__(self, "channels", _default_channels(self.node_id))
        kinds = tuple(k for _, k in cm.ACC_CHANNELS[self.node_id])
        if tuple(c.kind for c in self.channels) != kinds:
            raise ValueError(f"ACC{self.node_id} channel kinds must be {kinds}")
