"""The one configuration tree of a system: every board, wire and the plant, with every default.

`--set KEY=VALUE` addresses this tree (`bus.bitrate`, `pc.rt.latency_std_ns`,
`acc.0.clock.ppm`, `sp.adc.bits`, `plant.joints.2.stiffness`, `servo.z.bandwidth_hz` ...).

Every section checks its own fields in `__post_init__` (ValueError starting with the field's
name; `harness.config` puts the section's dotted path in front), so no tree with a bad value
can be built.

The firmware's nominal robot numbers (kinematics, encoder resolutions, torque per volt,
inertias, limits, force-sensor gains) are derived from the plant's nominal configuration
(`plant`, the robot as built to drawing), because that is where the drawing's numbers live;
the true plant differs from them only by `plant.errors`.  Those that appear in the firmware
sections of this tree are listed in `SystemConfig.UNSETTABLE` and cannot be set.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import ClassVar

from emulator.boards.hwconfig import AccBoardConfig, AdcConfig, ClockConfig
from emulator.can.bitrate import bit_time_ns
from emulator.clock import DEFAULT_EPOCH_NS
from emulator.dpm import DpmConfig
from emulator.relay import RelayConfig
from emulator.timing import RtTimerConfig
from emulator.traffic import TrafficConfig
from firmware import canmatrix as cm
from firmware.acc import AccChannelConfig, AccConfig
from firmware.kinematics import KinematicParams
from firmware.milling import MillSettings
from firmware.pc import PcConfig
from firmware.safety import SafetyConfig
from plant.config import JOINT_NAMES, SPINDLE, PlantConfig

ACC_NODES = (cm.NODE_ACC1, cm.NODE_ACC2, cm.NODE_ACC3)
# Firmware channel name -> plant amplifier/encoder channel: the wiring, by name, from the
# plant's own numbering (the firmware's axis order is cm.AXES; the assembly never relies on
# the two being the same).
AXIS_INDEX = {**{name: i for i, name in enumerate(JOINT_NAMES)}, "spindle": SPINDLE}


@dataclass(frozen=True)
class BusConfig:
    """The CAN bus."""

    bitrate: int = 1_000_000
    epoch_ns: int = DEFAULT_EPOCH_NS  # trace timestamps = epoch + simulated time
    tx_queue_len: int = 32
    name: str = "can0"

    def __post_init__(self) -> None:
        bit_time_ns(self.bitrate)  # the one bitrate rule; its message starts "bitrate"
        if self.tx_queue_len < 1:
            raise ValueError(f"tx_queue_len: must be at least 1, got {self.tx_queue_len}")


@dataclass(frozen=True)
class PcSection:
    """The Industrial PC: RT timer oscillator, its latency model and the RT-loop firmware."""

    clock: ClockConfig = field(default_factory=lambda: ClockConfig(
        period_ns=18_200_000, ppm=30.0, phase_ns=0, boot_ns=2_000_000))
    rt: RtTimerConfig = field(default_factory=RtTimerConfig)
    firmware: PcConfig = field(default_factory=PcConfig)

    def __post_init__(self) -> None:
        if self.rt.compute_ns >= self.clock.period_ns:
            raise ValueError("rt.compute_ns: must be shorter than the RT period clock.period_ns "
                             "(a longer loop is an overrun fault, not a configuration)")


@dataclass(frozen=True)
class AccSection:
    """One Axis Control Card: its servo-interrupt oscillator and DAC."""

    clock: ClockConfig
    hw: AccBoardConfig = field(default_factory=AccBoardConfig)


def _default_accs() -> tuple[AccSection, AccSection, AccSection]:
    # Each card has its own crystal: different errors and power-up phases, as on the bench.
    return (
        AccSection(ClockConfig(1_000_000, ppm=20.0, phase_ns=130_000, boot_ns=10_000_000)),
        AccSection(ClockConfig(1_000_000, ppm=-12.0, phase_ns=410_000, boot_ns=11_000_000)),
        AccSection(ClockConfig(1_000_000, ppm=7.0, phase_ns=770_000, boot_ns=12_000_000)),
    )


@dataclass(frozen=True)
class SpSection:
    """The Safety Processor: A/D clock and converter, firmware thresholds and checks."""

    clock: ClockConfig = field(default_factory=lambda: ClockConfig(
        period_ns=1_000_000, ppm=-15.0, phase_ns=290_000, boot_ns=8_000_000))
    adc: AdcConfig = field(default_factory=AdcConfig)
    firmware: SafetyConfig = field(default_factory=SafetyConfig)

    def __post_init__(self) -> None:
        if self.adc.conversion_ns >= self.clock.period_ns:
            raise ValueError("adc.conversion_ns: must be shorter than the A/D period "
                             "clock.period_ns")


@dataclass(frozen=True)
class AxisTuning:
    """Servo design targets of one axis (the gains follow from these and the inertia)."""

    bandwidth_hz: float = 8.0
    damping: float = 1.0
    ferr_limit: float = 0.02  # rad or m
    v_max: float = 1.5  # rad/s or m/s
    friction_ff: float = 0.0  # N m or N: Coulomb feed-forward (commissioning estimate)
    friction_ff_vel: float = 1e-6  # rad/s or m/s: reference speed of the whole feed-forward

    def __post_init__(self) -> None:
        for name in ("bandwidth_hz", "damping", "ferr_limit", "v_max", "friction_ff_vel"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}: must be > 0, got {getattr(self, name)}")
        if self.friction_ff < 0:
            raise ValueError(f"friction_ff: must be >= 0, got {self.friction_ff}")


@dataclass(frozen=True)
class ServoTuning:
    """Per-axis servo tuning of the ACC firmware."""

    # friction_ff: the Coulomb friction measured at commissioning (the drive effort to creep
    # up minus down, halved), here the drawing's values; docs/firmware.md explains why.
    # ferr_limit: theta1 1.5 mrad, theta2 2.5 mrad and Z 0.5 mm, commissioned at more than 3
    # times the worst fault-free following error of any scenario (docs/firmware.md,
    # "Following-error window"), so that a stuck DAC while milling trips the ACC before the
    # burr leaves the planned path by 1 mm; roll and pitch keep the drawing's 30 mrad.
    theta1: AxisTuning = field(default_factory=lambda: AxisTuning(8.0, 1.0, 0.0015, 1.5, 1.5))
    theta2: AxisTuning = field(default_factory=lambda: AxisTuning(8.0, 1.0, 0.0025, 2.0, 1.0))
    z: AxisTuning = field(default_factory=lambda: AxisTuning(8.0, 1.0, 0.0005, 0.2, 10.0))
    roll: AxisTuning = field(default_factory=lambda: AxisTuning(8.0, 1.0, 0.03, 3.0, 0.1))
    # pitch at 20 Hz: commissioned for the moment of the cutting force on its light inertia
    # (docs/firmware.md, "Commissioning values"); at 8 Hz it yielded 4.6 times the structure.
    pitch: AxisTuning = field(default_factory=lambda: AxisTuning(20.0, 1.0, 0.03, 3.0, 0.1))

    def axis(self, name: str) -> AxisTuning:
        return getattr(self, name)


@dataclass(frozen=True)
class ProbeConfig:
    """What the system records besides the firmware's own probes."""

    truth_every_ticks: int = 4  # plant ground truth, every N servo ticks of ACC1 (250 Hz)

    def __post_init__(self) -> None:
        if self.truth_every_ticks < 1:
            raise ValueError(f"truth_every_ticks: must be >= 1, got {self.truth_every_ticks}")


@dataclass(frozen=True)
class SystemConfig:
    """Everything a system is built from."""

    bus: BusConfig = field(default_factory=BusConfig)
    pc: PcSection = field(default_factory=PcSection)
    acc: tuple[AccSection, AccSection, AccSection] = field(default_factory=_default_accs)
    sp: SpSection = field(default_factory=SpSection)
    dpm: DpmConfig = field(default_factory=DpmConfig)
    relay: RelayConfig = field(default_factory=RelayConfig)
    servo: ServoTuning = field(default_factory=ServoTuning)
    probes: ProbeConfig = field(default_factory=ProbeConfig)
    traffic: TrafficConfig = field(default_factory=TrafficConfig)
    plant: PlantConfig = field(default_factory=PlantConfig)
    mill: MillSettings = field(default_factory=MillSettings)  # the `mill` verb's settings

    # Keys of the tree that cannot be set, and why; harness.config refuses them with the reason
    # (`*` stands for any index).
    # The firmware's nominal robot model is the robot as built to drawing (`plant`; a true
    # robot that differs from it is `plant.errors`), its converter and timer settings are the
    # hardware's, its node IDs are the CAN matrix's.  The tree always holds the values the
    # firmware uses (derived in __post_init__), so a summary shows what ran.
    UNSETTABLE: ClassVar[dict[str, str]] = {
        "pc.firmware.period_ns": "derived from pc.clock.period_ns (the RT timer); set that",
        "pc.firmware.kin.l1_m": "derived from plant.geometry.l1_m; a true link that differs "
                                "from the firmware's model is plant.errors.l1_m",
        "pc.firmware.kin.l2_m": "derived from plant.geometry.l2_m; a true link that differs "
                                "from the firmware's model is plant.errors.l2_m",
        "pc.firmware.kin.tool_offset_m": "derived from the offset of plant.initial_tool; a true "
                                         "offset that differs is plant.errors.tool_offset_m",
        "pc.firmware.kin.z_sag_m": "derived from plant.joints.2 (gravity mass, stiffness) and "
                                   "plant.gravity_mps2",
        "pc.firmware.force.sensor_offset_m": "derived from plant.geometry.sensor_offset_m",
        "pc.firmware.force.probe_radius_m": "derived from the radius of plant tool ball_probe",
        "pc.firmware.force.gravity_mps2": "derived from plant.gravity_mps2",
        "pc.firmware.tool_name": "derived from plant.initial_tool (the tool mounted at boot)",
        "pc.firmware.joint_limits": "derived from plant.joints.N.lower_limit and upper_limit",
        "pc.firmware.node_id": "fixed by the CAN matrix (firmware/canmatrix.py)",
        "pc.firmware.acc_nodes": "fixed by the CAN matrix (firmware/canmatrix.py)",
        "pc.firmware.sp_node": "fixed by the CAN matrix (firmware/canmatrix.py)",
        "sp.firmware.node_id": "fixed by the CAN matrix (firmware/canmatrix.py)",
        "sp.firmware.ad_bits": "derived from sp.adc.bits (the converter); set that",
        "sp.firmware.ad_range_v": "derived from sp.adc.range_v (the converter); set that",
        "sp.firmware.force_gain": "derived from plant.sensor.volts_per_unit (the sensor's "
                                  "calibration sheet); sp.firmware.force_offset_v is settable",
        "sp.firmware.redundant_counts_per_unit": "derived from plant.joints.N (the redundant "
                                                 "encoders and gearing)",
        # The robot's kinematic structure (SCARA with a prismatic Z; the wiring is by name).
        "plant.joints.*.name": "fixed: the joints of the SCARA are theta1 theta2 z roll pitch",
        "plant.joints.*.prismatic": "fixed: Z is the one prismatic joint of the SCARA",
        "plant.tools.*.name": "fixed: verbs and scenarios pick tools by these names "
                              "(the PC's probe radius is the ball_probe's)",
    }

    def __post_init__(self) -> None:
        # Each section validates itself; here only the derivation of the firmware's hardware
        # and nominal-model numbers (see UNSETTABLE), recomputed on every replace.
        p = self.plant
        by_name = {j.name: j for j in p.joints}
        joints = [by_name[name] for name in cm.AXES]  # the firmware's axis order, by name
        tool = p.tool(p.initial_tool)
        x, y, z = tool.offset_m
        zj = by_name["z"]
        kin = KinematicParams(l1_m=p.geometry.l1_m, l2_m=p.geometry.l2_m,
                              tool_offset_m=(x, y, z), elbow=self.pc.firmware.kin.elbow,
                              z_sag_m=zj.gravity_mass_kg * p.gravity_mps2 / zj.stiffness)
        try:
            force = replace(self.pc.firmware.force, sensor_offset_m=p.geometry.sensor_offset_m,
                            probe_radius_m=p.tool("ball_probe").radius_m,
                            gravity_mps2=p.gravity_mps2)
            pc_fw = replace(self.pc.firmware, period_ns=self.pc.clock.period_ns, kin=kin,
                            force=force, tool_name=p.initial_tool,
                            joint_limits=tuple((j.lower_limit, j.upper_limit) for j in joints))
        except ValueError as exc:
            raise ValueError(self._derived_error("pc.firmware", exc)) from None
        if not all(p.sensor.volts_per_unit):
            raise ValueError("plant.sensor.volts_per_unit: must be non-zero "
                             "(sp.firmware.force_gain is its inverse)")
        try:
            sp_fw = replace(self.sp.firmware, ad_bits=self.sp.adc.bits,
                            ad_range_v=self.sp.adc.range_v,
                            force_gain=tuple(1.0 / v for v in p.sensor.volts_per_unit),
                            redundant_counts_per_unit=tuple(j.output_counts_per_unit
                                                            for j in joints))
        except ValueError as exc:
            raise ValueError(self._derived_error("sp.firmware", exc)) from None
        object.__setattr__(self, "pc", replace(self.pc, firmware=pc_fw))
        object.__setattr__(self, "sp", replace(self.sp, firmware=sp_fw))
        for i in range(len(ACC_NODES)):
            self.acc_firmware(i)  # a plant number the ACC firmware cannot use fails here

    def _derived_error(self, section: str, exc: Exception) -> str:
        """A derived value the firmware refuses: name the key it came from."""
        text = str(exc)
        field = text.split(":")[0].split(",")[0].strip()
        why = self.UNSETTABLE.get(f"{section}.{field}", "derived from other keys")
        return f"{section}.{text} ({why})"

    def acc_firmware(self, index: int) -> AccConfig:
        """ACC `index`'s firmware configuration: nominal joint numbers from the plant, tuning
        from `servo`, timing from the clocks."""
        node = ACC_NODES[index]
        p = self.plant
        chans = []
        for name, kind in cm.ACC_CHANNELS[node]:
            if kind == "rpm":
                chans.append(AccChannelConfig(name, kind, counts_per_unit=0.0,
                                              torque_per_volt=p.spindle.rpm_per_volt))
                continue
            j = p.joints[AXIS_INDEX[name]]
            t = self.servo.axis(name)
            try:
                chans.append(AccChannelConfig(
                    name, kind, counts_per_unit=j.motor_counts_per_unit,
                    torque_per_volt=j.output_torque_per_volt, inertia=j.nominal_inertia,
                    gravity_load=p.gravity_loads[AXIS_INDEX[name]], limit_min=j.lower_limit,
                    limit_max=j.upper_limit, ferr_limit=t.ferr_limit, v_max=t.v_max,
                    bandwidth_hz=t.bandwidth_hz, damping=t.damping,
                    friction_ff=t.friction_ff, friction_ff_vel=t.friction_ff_vel))
            except ValueError as exc:
                raise ValueError(f"plant.joints.{AXIS_INDEX[name]}: the ACC firmware's "
                                 f"nominal numbers follow from this joint ({exc})") from None
        sec = self.acc[index]
        return AccConfig(node_id=node, channels=(chans[0], chans[1]),
                         servo_period_ns=sec.clock.period_ns,
                         pc_period_ns=self.pc.clock.period_ns,
                         dac_volts=sec.hw.dac_volts, dac_bits=sec.hw.dac_bits)
