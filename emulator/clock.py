"""Integer-nanosecond time and board oscillators."""

from __future__ import annotations

from dataclasses import dataclass

NS_PER_S = 1_000_000_000
DEFAULT_EPOCH_NS = 1_767_225_600 * NS_PER_S  # 2026-01-01T00:00:00Z


def ns(seconds: float) -> int:
    """Seconds (configuration, reports) -> integer nanoseconds (SimPy time)."""
    return round(seconds * NS_PER_S)


def seconds(t_ns: int) -> float:
    """Integer nanoseconds -> float seconds, for reports only."""
    return t_ns / NS_PER_S


@dataclass(frozen=True)
class Oscillator:
    """A board's crystal: nominal period, frequency error and start phase.

    Tick n happens at `phase_ns + n * period_ns * (1 + ppm*1e-6)` of true time, computed from n
    (never accumulated) so that no rounding error builds up over a long run.  A positive ppm
    means the crystal is slow: its ticks come later than nominal.
    """

    period_ns: int
    ppm: float = 0.0
    phase_ns: int = 0

    def tick_time(self, n: int) -> int:
        """True (simulation) time of the board's tick n."""
        if self.ppm == 0.0:
            return self.phase_ns + n * self.period_ns
        return self.phase_ns + round(n * self.period_ns * (1.0 + self.ppm * 1e-6))

    def local_time(self, t_ns: int) -> int:
        """What the board's own clock reads at true time t (its counter times nominal period)."""
        if self.ppm == 0.0:
            return t_ns - self.phase_ns
        return round((t_ns - self.phase_ns) / (1.0 + self.ppm * 1e-6))
