"""The boards' hardware configuration: oscillators, DAC and A/D converters.

Plain dataclasses, kept out of the board modules that mypyc compiles (issue 8): a compiled
dataclass would check and coerce its field types at construction (an int `ppm` would become a
float, a float `period_ns` a TypeError), and the configuration tree is built and rebuilt by
`harness.config` from what users write.
"""

from __future__ import annotations

from dataclasses import dataclass

from emulator.clock import Oscillator

DAC_FULL_SCALE = 32767
DAC_VOLTS = 10.0


@dataclass(frozen=True)
class ClockConfig:
    """A board's oscillator: nominal period, frequency error and start phase."""

    period_ns: int
    ppm: float = 0.0
    phase_ns: int = 0
    boot_ns: int = 5_000_000  # reset released to first instruction (boot-up frame follows)

    def __post_init__(self) -> None:
        if self.period_ns <= 0:
            raise ValueError(f"period_ns: must be positive, got {self.period_ns}")
        if not -1000.0 <= self.ppm <= 1000.0:
            raise ValueError(f"ppm: {self.ppm} is not a crystal's error (|ppm| <= 1000)")
        if self.phase_ns < 0:
            raise ValueError(f"phase_ns: must be >= 0, got {self.phase_ns}")
        if self.boot_ns < 0:
            raise ValueError(f"boot_ns: must be >= 0, got {self.boot_ns}")

    def oscillator(self) -> Oscillator:
        return Oscillator(self.period_ns, self.ppm, self.phase_ns)


@dataclass(frozen=True)
class AccBoardConfig:
    """Hardware of one ACC (the clock is configured per card in SystemConfig)."""

    dac_bits: int = 16
    dac_volts: float = DAC_VOLTS

    def __post_init__(self) -> None:
        if self.dac_bits not in range(8, 25):
            raise ValueError(f"dac_bits: 8..24, got {self.dac_bits}")
        if not self.dac_volts > 0:
            raise ValueError(f"dac_volts: must be > 0, got {self.dac_volts}")


@dataclass(frozen=True)
class AdcConfig:
    """The force-sensor A/D subsystem: 6 channels converted in sequence after sample-and-hold."""

    bits: int = 12
    range_v: float = 10.0  # bipolar input range +-range_v
    conversion_ns: int = 60_000  # hold to last channel converted (6 x 10 us)

    def __post_init__(self) -> None:
        if self.bits not in range(8, 25):
            raise ValueError(f"bits: 8..24, got {self.bits}")
        if not self.range_v > 0:
            raise ValueError(f"range_v: must be > 0, got {self.range_v}")
        if self.conversion_ns < 0:
            raise ValueError(f"conversion_ns: must be >= 0, got {self.conversion_ns}")
