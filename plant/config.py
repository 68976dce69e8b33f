"""The plant's configuration: one frozen dataclass tree holding every default.

The numbers describe a plausible large 5-axis SCARA of the IBM 7576 class on which ROBODOC was
built (reach about 0.8 m, payload of several kilograms), with a compliant 6-axis force sensor and
two tools.  `docs/plant.md` tabulates them and says where each comes from.

Units are SI throughout; a joint's "output units" are rad for the revolute joints and m for Z, and
every per-joint torque/force, stiffness, damping and friction is referred to the output shaft.

The configuration is "the robot as built to drawing" (nominal).  The true plant differs from it
only by the `errors` sub-tree (default zero), so that calibration and registration can be tested
against a known truth.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

G_MPS2 = 9.81

# Joint indices; the spindle has amplifier channel 5.
THETA1, THETA2, Z, ROLL, PITCH = 0, 1, 2, 3, 4
SPINDLE = 5
JOINT_NAMES = ("theta1", "theta2", "z", "roll", "pitch")


@dataclass(frozen=True)
class JointSpec:
    """One axis: motor, amplifier, transmission, compliant joint, friction, encoders, limits.

    `gear_ratio` is motor revolutions per output revolution (revolute) or per screw revolution
    (Z, belt reduction in front of the ball screw of lead `screw_lead_m`).  Friction acts on the
    motor side of the joint compliance (bearings, gear mesh, screw nut) but is given referred to
    the output, like every other per-joint number here.
    """

    name: str
    prismatic: bool
    gear_ratio: float
    motor_inertia_kgm2: float          # rotor + encoder, on the motor shaft
    output_inertia: float              # kg m^2 (or kg for Z): link side, typical configuration
    stiffness: float                   # N m/rad (or N/m) motor-to-output compliance
    damping: float                     # N m s/rad (or N s/m) structural damping of the compliance
    viscous_friction: float            # N m s/rad (or N s/m), output-referred
    coulomb_friction: float            # N m (or N), output-referred
    amps_per_volt: float               # amplifier transconductance, A/V
    current_limit_a: float             # amplifier current limit
    torque_constant_nm_per_a: float    # motor Kt
    motor_encoder_counts_per_rev: int  # quadrature counts per motor revolution
    output_encoder_counts_per_rev: int  # quadrature counts per output rev (Z: per screw lead)
    lower_limit: float                 # hard stops, output units
    upper_limit: float
    screw_lead_m: float = 0.0          # Z only: quill travel per screw revolution
    brake_holding: float = 0.0         # N m (or N) output-referred; 0 = no brake
    gravity_mass_kg: float = 0.0       # mass lifted by this axis (Z); 0 for the others
    stop_stiffness: float = 0.0        # hard-stop spring beyond the limits (0 = use `stiffness`)

    @property
    def transmission(self) -> float:
        """Output units per motor radian (rad/rad, or m/rad for Z)."""
        if self.prismatic:
            return self.screw_lead_m / (2.0 * math.pi * self.gear_ratio)
        return 1.0 / self.gear_ratio

    @property
    def motor_counts_per_unit(self) -> float:
        """Primary (motor-shaft) encoder counts per output rad (or per output m)."""
        return self.motor_encoder_counts_per_rev / (2.0 * math.pi * self.transmission)

    @property
    def output_counts_per_unit(self) -> float:
        """Redundant (output-shaft) encoder counts per output rad (or per output m)."""
        if self.prismatic:
            return self.output_encoder_counts_per_rev / self.screw_lead_m
        return self.output_encoder_counts_per_rev / (2.0 * math.pi)

    @property
    def output_torque_per_volt(self) -> float:
        """Output torque (N m) or force (N) per amplifier input volt, below the current limit."""
        return self.amps_per_volt * self.torque_constant_nm_per_a / self.transmission

    @property
    def max_output_torque(self) -> float:
        """Output torque (or force) at the amplifier current limit."""
        return self.current_limit_a * self.torque_constant_nm_per_a / self.transmission

    @property
    def reflected_motor_inertia(self) -> float:
        """Motor inertia seen at the output: Jm / transmission^2 (kg m^2 or kg)."""
        return self.motor_inertia_kgm2 / self.transmission ** 2

    @property
    def nominal_inertia(self) -> float:
        """Output-referred total inertia (link + reflected motor), typical configuration."""
        return self.output_inertia + self.reflected_motor_inertia


def _default_joints() -> tuple[JointSpec, ...]:
    # Damping of each compliance is about 5 % of critical for the motor-against-link mode;
    # stiffnesses are chosen so that every joint mode stays below ~800 rad/s, which keeps the
    # semi-implicit integrator accurate at the 0.5 ms internal step (checked in PlantConfig).
    return (
        JointSpec("theta1", False, gear_ratio=100.0, motor_inertia_kgm2=3.0e-4,
                  output_inertia=4.1, stiffness=2.0e5, damping=60.0,
                  viscous_friction=5.0, coulomb_friction=1.5, amps_per_volt=1.0,
                  current_limit_a=8.0, torque_constant_nm_per_a=0.5,
                  motor_encoder_counts_per_rev=8000, output_encoder_counts_per_rev=80000,
                  lower_limit=-math.radians(150.0), upper_limit=math.radians(150.0)),
        JointSpec("theta2", False, gear_ratio=80.0, motor_inertia_kgm2=1.5e-4,
                  output_inertia=1.0, stiffness=1.0e5, damping=22.0,
                  viscous_friction=3.0, coulomb_friction=1.0, amps_per_volt=1.0,
                  current_limit_a=8.0, torque_constant_nm_per_a=0.3,
                  motor_encoder_counts_per_rev=8000, output_encoder_counts_per_rev=80000,
                  lower_limit=-math.radians(145.0), upper_limit=math.radians(145.0)),
        JointSpec("z", True, gear_ratio=2.0, motor_inertia_kgm2=1.0e-5,
                  output_inertia=6.0, stiffness=1.0e6, damping=160.0,
                  viscous_friction=200.0, coulomb_friction=10.0, amps_per_volt=0.5,
                  current_limit_a=5.0, torque_constant_nm_per_a=0.15,
                  motor_encoder_counts_per_rev=8000, output_encoder_counts_per_rev=10000,
                  lower_limit=0.20, upper_limit=0.60, screw_lead_m=0.010,
                  brake_holding=400.0, gravity_mass_kg=6.0),
        JointSpec("roll", False, gear_ratio=50.0, motor_inertia_kgm2=2.0e-5,
                  output_inertia=0.02, stiffness=4.0e3, damping=0.75,
                  viscous_friction=0.2, coulomb_friction=0.1, amps_per_volt=1.0,
                  current_limit_a=4.0, torque_constant_nm_per_a=0.1,
                  motor_encoder_counts_per_rev=4000, output_encoder_counts_per_rev=40000,
                  lower_limit=-math.radians(270.0), upper_limit=math.radians(270.0)),
        JointSpec("pitch", False, gear_ratio=50.0, motor_inertia_kgm2=1.0e-5,
                  output_inertia=0.01, stiffness=3.0e3, damping=0.45,
                  viscous_friction=0.2, coulomb_friction=0.1, amps_per_volt=1.0,
                  current_limit_a=4.0, torque_constant_nm_per_a=0.1,
                  motor_encoder_counts_per_rev=4000, output_encoder_counts_per_rev=40000,
                  lower_limit=-math.radians(100.0), upper_limit=math.radians(100.0)),
    )


@dataclass(frozen=True)
class LinkSpec:
    """Mass properties of the two SCARA links (the 2x2 configuration-dependent inertia).

    Link 2 lumps the Z column, quill, wrist, sensor and tool.  Roll and pitch use their
    `JointSpec.output_inertia` (small, decoupled: the wrist is light next to the arm).
    """

    m1_kg: float = 15.0
    lc1_m: float = 0.2125            # centre of mass of link 1 from the theta-1 axis
    i1_kgm2: float = 0.23            # about its own centre of mass
    m2_kg: float = 12.0
    lc2_m: float = 0.25              # from the theta-2 axis
    i2_kgm2: float = 0.25
    pitch_gravity_moment_kgm: float = 0.06  # (mass below the pitch axis) x (its COM distance)


@dataclass(frozen=True)
class ToolSpec:
    """A tool: its sphere (ball probe or ball-nosed burr) and where it sits in the flange frame.

    `offset_m` is the sphere centre from the wrist centre W in the flange frame
    (architecture.md: tip = W + R @ offset).  `shaft_*` describe the slender part below the
    sensor, whose bending makes the end-effector much softer sideways than along its axis.
    """

    name: str
    offset_m: tuple[float, float, float]
    radius_m: float
    mass_kg: float
    com_m: tuple[float, float, float]   # tool centre of mass, flange frame, from W
    shaft_length_m: float
    shaft_diameter_m: float
    youngs_modulus_pa: float = 2.0e11   # stainless steel
    cutter: bool = False


def _default_tools() -> tuple[ToolSpec, ...]:
    return (
        ToolSpec("ball_probe", offset_m=(0.0, 0.0, 0.25), radius_m=0.0015, mass_kg=0.35,
                 com_m=(0.0, 0.0, 0.13), shaft_length_m=0.15, shaft_diameter_m=0.010),
        ToolSpec("cutter", offset_m=(0.0, 0.0, 0.28), radius_m=0.003, mass_kg=0.9,
                 com_m=(0.0, 0.0, 0.12), shaft_length_m=0.12, shaft_diameter_m=0.012,
                 cutter=True),
    )


@dataclass(frozen=True)
class GeometrySpec:
    """Arm geometry (nominal) and the fixed layout of the work cell in the base frame."""

    l1_m: float = 0.425
    l2_m: float = 0.375
    sensor_offset_m: float = 0.05      # sensor origin on the tool axis, from W (flange frame z)
    table_height_m: float = 0.0        # base plate the fixtures stand on


@dataclass(frozen=True)
class SensorSpec:
    """6-axis force/torque sensor between wrist and tool (strain-gauge, analog outputs)."""

    stiffness: tuple[float, ...] = (2.0e6, 2.0e6, 4.0e6, 3.0e3, 3.0e3, 4.0e3)  # N/m, N m/rad
    volts_per_unit: tuple[float, ...] = (0.05, 0.05, 0.05, 0.5, 0.5, 0.5)  # V/N, V/(N m)
    offset_v: tuple[float, ...] = (0.012, -0.008, 0.020, 0.004, -0.006, 0.002)
    noise_std_v: tuple[float, ...] = (0.004, 0.004, 0.006, 0.002, 0.002, 0.002)
    saturation_v: float = 10.0         # +-200 N, +-20 N m full scale
    damping_time_s: float = 3.0e-4     # structural damping of sensor + tool: D = this * K


@dataclass(frozen=True)
class ContactSpec:
    """Defaults of the penalty contact (per primitive overrides live on the primitive)."""

    stiffness_n_per_m: float = 1.0e6
    tangential_ratio: float = 0.5      # tangential (stick) spring / normal spring
    damping_s_per_m: float = 5.0       # Hunt-Crossley: F = k pen (1 + d * approach speed)
    friction: float = 0.3
    pin_friction: float = 0.1          # polished titanium head, wet
    pin_stiffness_n_per_m: float = 2.0e6
    newton_iterations: int = 4
    newton_tol_m: float = 1.0e-9


# Where the femur block stands today: the CT origin (centre of the bone block's top face).
FEMUR_DEFAULT_POSE = (0.56, 0.0, 0.10, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class FemurBlockSpec:
    """Femur phantom fixed to the base: a holder, a bone block and three locator pins.

    `pose` = (x, y, z, rx, ry, rz) (m, rad) places the whole block: p_base = R p_ct + t with
    R = Rz(rz) Ry(ry) Rx(rx).  The CT frame has its origin at the centre of the bone block's
    top face, z out of the bone.  The boxes below are given in the base frame *at the default
    pose* (0.56, 0, 0.10, 0, 0, 0), i.e. CT = box - (0.56, 0, 0.10); another pose moves them
    rigidly.  Pins: `pins_ct_m` the centre of each head's top face and `pin_axes_ct` its axis
    (out of the bone, normalised; tilted pins lean), both in the CT frame.
    """

    pose: tuple[float, float, float, float, float, float] = (0.56, 0.0, 0.10, 0.0, 0.0, 0.0)
    holder_min_m: tuple[float, float, float] = (0.50, -0.08, 0.0)
    holder_max_m: tuple[float, float, float] = (0.62, 0.08, 0.04)
    bone_min_m: tuple[float, float, float] = (0.52, -0.05, 0.04)
    bone_max_m: tuple[float, float, float] = (0.60, 0.05, 0.10)
    pins_ct_m: tuple[tuple[float, float, float], ...] = (
        (-0.03, -0.04, 0.005), (0.03, 0.0, 0.005), (-0.03, 0.04, 0.005))
    pin_axes_ct: tuple[tuple[float, float, float], ...] = ((0.0, 0.0, 1.0),) * 3
    pin_length_m: float = 0.020
    pin_radius_m: float = 0.0025
    socket_radius_m: float = 0.00125   # hex socket "about 2.5 mm across"
    socket_half_angle_rad: float = math.radians(45.0)  # the cone that approximates the hex
    cortical_thickness_m: float = 0.003
    voxel_m: float = 0.0005
    cortical_hardness: float = 1.0
    cancellous_hardness: float = 0.25
    cutting_damping_n_s_per_m: float = 6000.0  # F = c * hardness * feed rate (spindle at speed)
    stalled_damping_n_s_per_m: float = 2.0e7   # spindle stopped: the burr barely creeps
    extender_length_m: float = 0.040           # pin extender: a rod seated in the socket
    extender_radius_m: float = 0.001

    def __post_init__(self) -> None:
        if len(self.pose) != 6:
            raise ValueError("femur.pose: 6 values (x, y, z, rx, ry, rz)")
        if len(self.pins_ct_m) != len(self.pin_axes_ct) or len(self.pins_ct_m) < 3:
            raise ValueError("femur.pins_ct_m and femur.pin_axes_ct: one axis per pin, >= 3")
        for i, a in enumerate(self.pin_axes_ct):
            n = math.sqrt(sum(v * v for v in a))
            if len(a) != 3 or n < 1e-9 or a[2] / n < math.cos(math.radians(60.0)):
                raise ValueError(f"femur.pin_axes_ct[{i}]: a 3-vector within 60 degrees of "
                                 "the CT z axis")
        if self.extender_length_m <= 0.0 or self.extender_radius_m <= 0.0:
            raise ValueError("femur.extender_length_m and extender_radius_m: > 0")


@dataclass(frozen=True)
class PostSpec:
    """Calibration post: a vertical steel cylinder with a flat top."""

    centre_xy_m: tuple[float, float] = (0.45, -0.25)
    radius_m: float = 0.010
    height_m: float = 0.12


@dataclass(frozen=True)
class SpindleSpec:
    """Cutter spindle on a velocity-mode amplifier (amplifier channel 5)."""

    rpm_per_volt: float = 6000.0
    max_rpm: float = 60000.0
    time_constant_s: float = 0.15
    cutting_min_rpm: float = 10000.0   # below this the burr does not cut


@dataclass(frozen=True)
class HandSpec:
    """Surgeon's hand: spring-damper from the tool tip to a target point."""

    stiffness_n_per_m: float = 300.0
    damping_n_s_per_m: float = 30.0
    max_force_n: float = 60.0


@dataclass(frozen=True)
class ErrorSpec:
    """True-minus-nominal geometry (default zero), the subject of calibration/registration."""

    l1_m: float = 0.0
    l2_m: float = 0.0
    tool_offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    sensor_rotation_rad: tuple[float, float, float] = (0.0, 0.0, 0.0)  # mounting (rx, ry, rz)
    joint_offsets: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0)  # encoder zero errors


@dataclass(frozen=True)
class PlantConfig:
    """Everything the plant is built from.  Frozen; `validate()` runs at construction."""

    joints: tuple[JointSpec, ...] = field(default_factory=_default_joints)
    links: LinkSpec = field(default_factory=LinkSpec)
    geometry: GeometrySpec = field(default_factory=GeometrySpec)
    tools: tuple[ToolSpec, ...] = field(default_factory=_default_tools)
    sensor: SensorSpec = field(default_factory=SensorSpec)
    contact: ContactSpec = field(default_factory=ContactSpec)
    femur: FemurBlockSpec = field(default_factory=FemurBlockSpec)
    post: PostSpec = field(default_factory=PostSpec)
    spindle: SpindleSpec = field(default_factory=SpindleSpec)
    hand: HandSpec = field(default_factory=HandSpec)
    errors: ErrorSpec = field(default_factory=ErrorSpec)
    initial_q: tuple[float, ...] = (0.0, math.pi / 2, 0.45, 0.0, 0.0)
    initial_tool: str = "ball_probe"
    max_step_s: float = 5.0e-4
    gravity_mps2: float = G_MPS2
    with_environment: bool = True      # femur block, pins, post and table

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Reject inconsistent configurations with a message naming the field."""
        if len(self.joints) != 5:
            raise ValueError("joints: exactly 5 JointSpec (theta1, theta2, z, roll, pitch)")
        if len(self.initial_q) != 5:
            raise ValueError("initial_q: 5 values")
        if not self.gravity_mps2 > 0:  # the PC identifies its tool's weight by it
            raise ValueError("gravity_mps2: must be > 0")
        if not 0.0 < self.max_step_s <= 2.0e-3:
            raise ValueError("max_step_s: must be in (0, 2 ms]")
        if self.initial_tool not in {t.name for t in self.tools}:
            raise ValueError(f"initial_tool: unknown tool {self.initial_tool!r}")
        for j in self.joints:
            if j.gear_ratio <= 0 or j.stiffness <= 0 or j.motor_inertia_kgm2 <= 0:
                raise ValueError(f"joints.{j.name}: gear_ratio, stiffness, motor_inertia_kgm2 > 0")
            if j.prismatic and j.screw_lead_m <= 0:
                raise ValueError(f"joints.{j.name}: prismatic joint needs screw_lead_m > 0")
            if not j.lower_limit < j.upper_limit:
                raise ValueError(f"joints.{j.name}: lower_limit < upper_limit")
            for name in ("output_inertia", "amps_per_volt", "torque_constant_nm_per_a",
                         "current_limit_a", "motor_encoder_counts_per_rev",
                         "output_encoder_counts_per_rev"):
                if not getattr(j, name) > 0:  # the drive, encoders and the firmware divide by them
                    raise ValueError(f"joints.{j.name}: {name} must be > 0")
            # Stability of the explicit spring term in the symplectic step: the motor-vs-link
            # mode (reduced inertia) must satisfy omega * h well below 2.
            mu = 1.0 / (1.0 / j.reflected_motor_inertia + 1.0 / j.output_inertia)
            omega = math.sqrt(j.stiffness / mu)
            if omega * self.max_step_s > 0.6:
                raise ValueError(f"joints.{j.name}: stiffness too high for output_inertia, "
                                 "motor inertia and max_step_s "
                                 f"(omega*h = {omega * self.max_step_s:.2f} > 0.6)")

    def joint(self, name: str) -> JointSpec:
        """The JointSpec called `name`."""
        for j in self.joints:
            if j.name == name:
                return j
        raise KeyError(name)

    def tool(self, name: str) -> ToolSpec:
        """The ToolSpec called `name`."""
        for t in self.tools:
            if t.name == name:
                return t
        raise KeyError(name)

    @property
    def gravity_loads(self) -> tuple[float, ...]:
        """Per joint: static gravity force (N) at `gravity_mps2` on the mass it lifts (Z only;
        positive = pulls towards -z): the one source of the weight for the plant and for the
        firmware's feed-forward."""
        return tuple(j.gravity_mass_kg * self.gravity_mps2 for j in self.joints)

    @property
    def gravity_load(self) -> float:
        """Static gravity force on Z (N), what a Z servo must hold."""
        return self.gravity_loads[Z]

    @property
    def motor_counts_per_unit(self) -> tuple[float, ...]:
        """Per joint: primary encoder counts per output rad (m for Z)."""
        return tuple(j.motor_counts_per_unit for j in self.joints)

    @property
    def output_counts_per_unit(self) -> tuple[float, ...]:
        """Per joint: redundant encoder counts per output rad (m for Z)."""
        return tuple(j.output_counts_per_unit for j in self.joints)

    @property
    def output_torque_per_volt(self) -> tuple[float, ...]:
        """Per joint: N m (N for Z) at the output per amplifier volt."""
        return tuple(j.output_torque_per_volt for j in self.joints)

    @property
    def nominal_inertia(self) -> tuple[float, ...]:
        """Per joint: output-referred inertia incl. reflected motor, typical configuration."""
        return tuple(j.nominal_inertia for j in self.joints)
