"""Operator commands: what the pendant (`PcHal.pendant_poll()`) hands to the PC.

Each command names the verb (`firmware.verbs.VERBS`) that executes it.  The PC runs commands
one after another in arrival order; a command whose verb is not registered is rejected with a
`command_rejected` report.  Units: rad and m for joints, m and rad for poses.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar


@dataclass(frozen=True)
class Command:
    """Base of every operator command."""

    verb: ClassVar[str] = ""


@dataclass(frozen=True)
class ServoOn(Command):
    """Wait for motor power (the operator's button closes the relay), then enable all axes.

    The PC can never switch power on; this only waits for it for up to `timeout_s`.
    """

    verb: ClassVar[str] = "servo_on"
    timeout_s: float = 60.0


PowerEnable = ServoOn  # the paper's "power on" is the operator's button; the PC only enables


@dataclass(frozen=True)
class ServoOff(Command):
    """Hold, then disable every amplifier."""

    verb: ClassVar[str] = "servo_off"


@dataclass(frozen=True)
class Hold(Command):
    """Hold the current set-point for `duration_s` (servo stays on)."""

    verb: ClassVar[str] = "hold"
    duration_s: float = 0.0


@dataclass(frozen=True)
class Wait(Command):
    """Do nothing for `duration_s` (servo state unchanged)."""

    verb: ClassVar[str] = "wait"
    duration_s: float = 1.0


@dataclass(frozen=True)
class MoveJoint(Command):
    """Synchronised joint-space move to q (theta1, theta2, z, roll, pitch) at a fraction of
    each joint's speed and acceleration limit."""

    verb: ClassVar[str] = "move_joint"
    q: tuple[float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0)
    speed_fraction: float = 0.5


@dataclass(frozen=True)
class MoveLinear(Command):
    """Straight line of the tool point to pose (x, y, z, yaw, pitch) at `speed_m_s`."""

    verb: ClassVar[str] = "move_linear"
    pose: tuple[float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0)
    speed_m_s: float = 0.02


@dataclass(frozen=True)
class Spindle(Command):
    """Cutter spindle speed (0 stops it); needs the servo on."""

    verb: ClassVar[str] = "spindle"
    rpm: float = 0.0


@dataclass(frozen=True)
class SetPauseThreshold(Command):
    """Write the force pause threshold to the DPM; optionally switch the pause check."""

    verb: ClassVar[str] = "set_pause_threshold"
    force_n: float = 44.5
    check_enabled: bool = True


@dataclass(frozen=True)
class ClearPause(Command):
    """Operator acknowledges a force pause: clear the SP's pause flag, resume the queue."""

    verb: ClassVar[str] = "clear_pause"


@dataclass(frozen=True)
class FaultReset(Command):
    """Operator acknowledges a fault: reset latched ACC faults, leave the fault state."""

    verb: ClassVar[str] = "fault_reset"
