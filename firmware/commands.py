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


# -- force sensing, force control and tactile search (docs/force-control.md) -----------------
@dataclass(frozen=True)
class IdentifyTool(Command):
    """Bias, mass and centre of mass of the tool by least squares: the pitch joint visits
    each of `pitches_rad` (absolute), the PC averages `samples` force blocks at rest at each,
    fits, then returns to the starting pose.  Free space required."""

    verb: ClassVar[str] = "identify_tool"
    pitches_rad: tuple[float, ...] = (-0.6, -0.3, 0.0, 0.3, 0.6)
    samples: int = 16
    settle_s: float = 0.4


@dataclass(frozen=True)
class Tare(Command):
    """Re-estimate the sensor bias at rest in free space (tool model kept)."""

    verb: ClassVar[str] = "tare"
    samples: int = 16


@dataclass(frozen=True)
class Teach(Command):
    """The pendant's teach button: record the current tool pose (nominal kinematics of the
    measured joints) in the PC's list of taught poses."""

    verb: ClassVar[str] = "teach"


@dataclass(frozen=True)
class GuardedMove(Command):
    """Move the tool point along `direction` (base frame) at `speed_m_s` until the force
    against the motion reaches `threshold_n` (then hold where the tool is: not an error) or
    `max_distance_m` has been travelled (reported as no contact)."""

    verb: ClassVar[str] = "guarded_move"
    direction: tuple[float, float, float] = (0.0, 0.0, -1.0)
    speed_m_s: float = 0.002
    threshold_n: float = 3.0
    max_distance_m: float = 0.01


@dataclass(frozen=True)
class PointOfContact(Command):
    """Paper 3.1: guarded move, back-off, adaptive steps, regression of force on position;
    the zero crossing is the point of contact.  `tare` re-zeroes the bias first."""

    verb: ClassVar[str] = "point_of_contact"
    direction: tuple[float, float, float] = (0.0, 0.0, -1.0)
    speed_m_s: float = 0.002
    threshold_n: float = 3.0
    max_distance_m: float = 0.01
    readings: int = 5  # the paper's "small number" of readings before contact is lost
    backoff_m: float = 2e-6  # the first step away (F_1)
    min_step_m: float = 1.5e-6  # no step finer than the encoders resolve (Z: 0.63 um/count)
    settle_s: float = 0.3
    samples: int = 8  # force blocks averaged per reading
    tare: bool = True
    retract_m: float = 0.002  # move clear of the surface afterwards
    in_contact: bool = False  # already pressed against the surface: no guarded move, no tare
    # (m/s)/N: while dwelling, the set-point also follows the force across `direction` (zero
    # lateral force: the tool is unbent, so the measured tool point is where the ball is);
    # 0 holds it still across, as against a flat surface
    lateral_gain: float = 0.0


@dataclass(frozen=True)
class FComply(Command):
    """Damping force control (paper 1.3, Figure 2) for `duration_s`.

    `frame`: "world", "tool", or a 3x3 rotation (rows, base <- constraint) given as 9 numbers
    row by row.  `force_n`: desired wrench in that frame (Fx Fy Fz Mx My Mz).  `gains`:
    (m/s)/N for forces and (rad/s)/(N m) for moments, 0 leaves the axis alone.  `deadband`
    (N, N m) about zero error.  `v_max_m_s` / `w_max_rad_s`: saturation.  `nonlinear`: the
    guiding gain K * exp(1 - max_force / |F|) of section 4.2.  The verb ends early when
    `settle_s` > 0 and every controlled error stayed inside `settle_tol` for that long.
    """

    verb: ClassVar[str] = "fcomply"
    frame: str | tuple[float, ...] = "world"
    force_n: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    gains: tuple[float, ...] = (5e-5, 5e-5, 5e-5, 0.0, 0.0, 0.0)
    deadband: tuple[float, ...] = (0.25, 0.25, 0.25, 0.02, 0.02, 0.02)
    v_max_m_s: float = 0.02
    w_max_rad_s: float = 0.2
    duration_s: float = 5.0
    nonlinear: bool = False
    max_force_n: float = 35.6  # 8 lbf
    min_force_n: float = 0.05
    settle_s: float = 0.0
    settle_tol: tuple[float, ...] = (0.5, 0.5, 0.5, 0.05, 0.05, 0.05)


@dataclass(frozen=True)
class CylinderCentre(Command):
    """Paper 3.2: three points of contact on the top (from above) and three on the edge
    (horizontally, `depth_m` below the top), plane + circle -> the top centre.

    `centre_m`: approximate ball-centre position touching the top centre (base frame);
    `radius_m`: approximate cylinder radius; `pose` orientation (yaw, pitch) kept throughout.
    """

    verb: ClassVar[str] = "cylinder_centre"
    centre_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    radius_m: float = 0.01
    yaw_rad: float = 0.0
    pitch_rad: float = 0.0
    top_fraction: float = 0.5  # top points at this fraction of the radius from the centre
    depth_m: float = 0.004
    clearance_m: float = 0.002
    hover_m: float = 0.01
    move_speed_m_s: float = 0.02
    first_azimuth_rad: float = 0.0


@dataclass(frozen=True)
class CalibrateTool(Command):
    """End-effector calibration (paper 3): fit the tool offset from the last `count` cylinder
    top centres found at different orientations (pivot model, docs/force-control.md) and use
    it in the PC's kinematics from now on."""

    verb: ClassVar[str] = "calibrate_tool"
    count: int = 0  # 0: every centre found so far
    max_residual_m: float = 2e-4  # refuse a fit worse than this (RMS)


@dataclass(frozen=True)
class BallInCone(Command):
    """Paper 3.3 steps 2 and 3: from the taught approximate centre (`centre_index` into the
    taught poses) and normal (towards the taught point `top_index` at the end of the pin
    extender), fcomply with `force_n` into the socket along the normal and zero laterally;
    then a lateral check (a seat holds against `wiggle_n`, a flat spot slides) and the
    surgeon's prompt (`confirm_seat` report).  Answer with ConfirmSeat."""

    verb: ClassVar[str] = "ball_in_cone"
    centre_index: int = -1
    top_index: int = -2
    force_n: float = 3.0
    # seating: the same gain (m/s)/N and deadband on the three axes (a ball pushed by a
    # constant force through an isotropic damper slides down a flank to the apex); bounded
    # by the stiff seat along the normal (5.3e5 N/m: T G k = 0.48, stable)
    seat_gain: float = 5e-5
    seat_deadband_n: float = 0.1
    seat_s: float = 15.0  # at most this long (a ball far up a flank slides about 0.06 mm/s)
    # seated: contact along the normal >= seat_min_n with the lateral force <= seat_ratio
    # times it, for seat_hold_s (on a 45-degree flank the ratio is 0.82 to 1.22)
    seat_min_n: float = 1.0
    seat_ratio: float = 0.25
    seat_hold_s: float = 0.5
    # the lateral check: push sideways (the shaft's bending, 2e4 N/m, is the soft spring)
    # while barely moving along the normal (Figure 2's band lets the Z axis rest)
    normal_gain: float = 1e-5
    lateral_gain: float = 4e-4
    normal_deadband_n: float = 1.0
    wiggle_n: float = 1.0
    wiggle_s: float = 1.5
    suspect_m: float = 3e-4  # lateral give under the wiggle above this: not a seat


@dataclass(frozen=True)
class ConfirmSeat(Command):
    """The surgeon's answer to the seat prompt: accept -> back away along the normal
    collecting force and displacement (point of contact, the pin's position); refuse ->
    retract `retract_m` along the normal and record nothing."""

    verb: ClassVar[str] = "confirm_seat"
    accept: bool = True
    retract_m: float = 0.005
    # the back-away keeps the lateral force at zero (PointOfContact.lateral_gain): a shaft
    # left bent against a flank would hold the ball on it while backing away.  Bounded by
    # the stiff vertical seen across a pin tilted ~30 degrees (1.2e5 N/m: T G k = 0.44)
    lateral_gain: float = 2e-4


@dataclass(frozen=True)
class Register(Command):
    """CT-to-robot registration from the last len(pins_ct_m) pins found (in order) and the
    plan's CT coordinates of the same pins; `target_ct_m` for the predicted TRE."""

    verb: ClassVar[str] = "register"
    pins_ct_m: tuple[tuple[float, float, float], ...] = ()
    target_ct_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
