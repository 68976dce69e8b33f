"""The one configuration tree of a system: every board, wire and the plant, with every default.

`--set KEY=VALUE` addresses this tree (`bus.bitrate`, `pc.rt.latency_std_ns`,
`acc.0.clock.ppm`, `sp.adc.bits`, `plant.joints.2.stiffness`, `servo.z.bandwidth_hz` ...).

The firmware's nominal robot numbers (kinematics, encoder resolutions, torque per volt,
inertias, limits, force-sensor gains) are not in this tree: the assembly derives them from the
plant's nominal configuration (`plant`, the robot as built to drawing), because that is where
the drawing's numbers live.  The true plant differs from them only by `plant.errors`.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields

from emulator.boards.acc import AccBoardConfig
from emulator.boards.base import ClockConfig
from emulator.boards.pc import RtTimerConfig
from emulator.boards.safety import AdcConfig
from emulator.can.bitrate import bit_time_ns
from emulator.clock import DEFAULT_EPOCH_NS
from emulator.dpm import DpmConfig
from emulator.relay import RelayConfig
from firmware.milling import MillSettings
from firmware.pc import PcConfig
from firmware.safety import SafetyConfig
from plant.config import PlantConfig


@dataclass(frozen=True)
class BusConfig:
    """The CAN bus."""

    bitrate: int = 1_000_000
    epoch_ns: int = DEFAULT_EPOCH_NS  # trace timestamps = epoch + simulated time
    tx_queue_len: int = 32
    name: str = "can0"


@dataclass(frozen=True)
class PcSection:
    """The Industrial PC: RT timer oscillator, its latency model and the RT-loop firmware."""

    clock: ClockConfig = field(default_factory=lambda: ClockConfig(
        period_ns=18_200_000, ppm=30.0, phase_ns=0, boot_ns=2_000_000))
    rt: RtTimerConfig = field(default_factory=RtTimerConfig)
    firmware: PcConfig = field(default_factory=PcConfig)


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


@dataclass(frozen=True)
class AxisTuning:
    """Servo design targets of one axis (the gains follow from these and the inertia)."""

    bandwidth_hz: float = 8.0
    damping: float = 1.0
    ferr_limit: float = 0.02  # rad or m
    v_max: float = 1.5  # rad/s or m/s


@dataclass(frozen=True)
class ServoTuning:
    """Per-axis servo tuning of the ACC firmware."""

    theta1: AxisTuning = field(default_factory=lambda: AxisTuning(8.0, 1.0, 0.02, 1.5))
    theta2: AxisTuning = field(default_factory=lambda: AxisTuning(8.0, 1.0, 0.02, 2.0))
    z: AxisTuning = field(default_factory=lambda: AxisTuning(8.0, 1.0, 0.003, 0.2))
    roll: AxisTuning = field(default_factory=lambda: AxisTuning(8.0, 1.0, 0.03, 3.0))
    pitch: AxisTuning = field(default_factory=lambda: AxisTuning(8.0, 1.0, 0.03, 3.0))

    def axis(self, name: str) -> AxisTuning:
        return getattr(self, name)


@dataclass(frozen=True)
class ProbeConfig:
    """What the system records besides the firmware's own probes."""

    truth_every_ticks: int = 4  # plant ground truth, every N servo ticks of ACC1 (250 Hz)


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
    plant: PlantConfig = field(default_factory=PlantConfig)
    mill: MillSettings = field(default_factory=MillSettings)  # the `mill` verb's settings

    def validate(self) -> None:
        """Cross-field checks; ValueError naming the key."""
        try:
            bit_time_ns(self.bus.bitrate)
        except ValueError as exc:
            raise ValueError(f"bus.{exc}") from None
        for name, clk in [("pc.clock", self.pc.clock), ("sp.clock", self.sp.clock)] + [
                (f"acc.{i}.clock", a.clock) for i, a in enumerate(self.acc)]:
            if clk.period_ns <= 0:
                raise ValueError(f"{name}.period_ns: must be positive")
            if not -1000.0 <= clk.ppm <= 1000.0:
                raise ValueError(f"{name}.ppm: {clk.ppm} is not a crystal's error (|ppm| <= 1000)")
            if clk.phase_ns < 0 or clk.boot_ns < 0:
                raise ValueError(f"{name}: phase_ns and boot_ns must be >= 0")
        if self.sp.adc.bits not in range(8, 25):
            raise ValueError("sp.adc.bits: 8..24")
        nonneg = {
            "pc.rt.latency_min_ns": self.pc.rt.latency_min_ns,
            "pc.rt.latency_std_ns": self.pc.rt.latency_std_ns,
            "pc.rt.compute_ns": self.pc.rt.compute_ns,
            "sp.adc.conversion_ns": self.sp.adc.conversion_ns,
            "relay.close_delay_ns": self.relay.close_delay_ns,
            "relay.open_delay_ns": self.relay.open_delay_ns,
            "dpm.sp_access_ns": self.dpm.sp_access_ns,
            "dpm.pc_access_ns": self.dpm.pc_access_ns,
        }
        for key, value in nonneg.items():
            if value < 0:
                raise ValueError(f"{key}: must be >= 0, got {value}")
        if self.pc.rt.compute_ns >= self.pc.clock.period_ns:
            raise ValueError("pc.rt.compute_ns: must be shorter than the RT period "
                             "(a longer loop is an overrun fault, not a configuration)")
        if not self.sp.adc.range_v > 0:
            raise ValueError(f"sp.adc.range_v: must be > 0, got {self.sp.adc.range_v}")
        if self.sp.adc.conversion_ns >= self.sp.clock.period_ns:
            raise ValueError("sp.adc.conversion_ns: must be shorter than the A/D period")
        for i, a in enumerate(self.acc):
            if a.hw.dac_bits not in range(8, 25) or not a.hw.dac_volts > 0:
                raise ValueError(f"acc.{i}.hw: dac_bits 8..24 and dac_volts > 0")
        from firmware.dpm_map import MAP, N_SEMAPHORES

        end = max(addr + n for addr, n, *_ in MAP)
        if self.dpm.words < end or self.dpm.semaphores < N_SEMAPHORES:
            raise ValueError(f"dpm: the map needs words >= {end} and semaphores >= "
                             f"{N_SEMAPHORES}")
        if self.probes.truth_every_ticks < 1:
            raise ValueError("probes.truth_every_ticks: must be >= 1")
        for f in fields(self.servo):
            t = getattr(self.servo, f.name)
            if t.bandwidth_hz <= 0 or t.damping <= 0 or t.ferr_limit <= 0 or t.v_max <= 0:
                raise ValueError(f"servo.{f.name}: bandwidth_hz, damping, ferr_limit, v_max > 0")
        self.plant.validate()
