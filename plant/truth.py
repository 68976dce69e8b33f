"""What the plant reports: ground-truth records for oracles and probes (never for firmware)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple


@dataclass(frozen=True)
class ContactInfo:
    """One active contact: which surface, how deep, the force it puts on the tool."""

    key: str
    penetration_m: float
    normal: tuple[float, float, float]
    point_m: tuple[float, float, float]
    force_n: tuple[float, float, float]


@dataclass(frozen=True)
class Truth:
    """Ground truth for oracles and probes (never for firmware)."""

    t_s: float
    q: tuple[float, ...]                  # output-shaft positions (rad, m)
    qd: tuple[float, ...]
    motor_q: tuple[float, ...]            # motor positions, output units (q + joint deflection)
    motor_qd: tuple[float, ...]
    motor_angle_rad: tuple[float, ...]    # on the motor shafts
    motor_torque: tuple[float, ...]       # amplifier output, output-referred (N m, N)
    tip_m: tuple[float, float, float]     # true tool point (sphere centre), base frame
    tip_rigid_m: tuple[float, float, float]  # where it would be without end-effector deflection
    yaw_rad: float
    pitch_rad: float
    rotation: tuple[tuple[float, float, float], ...]
    tool: str
    contact_force_n: tuple[float, float, float]  # environment on the tool (contacts + cutting)
    hand_force_n: tuple[float, float, float]
    rig_force_n: tuple[float, float, float]
    contacts: tuple[ContactInfo, ...]
    pin_sockets_m: tuple[tuple[float, float, float], ...]  # mouth centre of each hex socket
    pin_seats_m: tuple[tuple[float, float, float], ...]    # seated ball-probe centre per pin
    removed_volume_m3: float
    spindle_rpm: float
    power: bool
    brakes: tuple[bool, ...]


class Probe(NamedTuple):
    """Cheap ground-truth sample (`Plant.probe()`), for oracles sampling at high rate."""

    tip_x_m: float               # true tool point (sphere centre), base frame, as Truth.tip_m
    tip_y_m: float
    tip_z_m: float
    yaw_rad: float               # q0 + q1 + q3
    pitch_rad: float             # q4
    contact_force_n: float       # magnitude of Truth.contact_force_n (contacts + cutting)
    q0: float                    # output-shaft positions (rad, m), as Truth.q
    q1: float
    q2: float
    q3: float
    q4: float
    power: bool                  # the amplifier power rail
