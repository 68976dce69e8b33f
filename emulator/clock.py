"""Integer-nanosecond time and board oscillators."""

from __future__ import annotations

from dataclasses import dataclass, field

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

    The crystal runs at f = f0 (1 + ppm 1e-6), the usual sign: a positive ppm is a fast crystal
    whose ticks come early.  Tick n happens at `phase_ns + n * period_ns / (1 + ppm*1e-6)` of
    true time, computed from n (never accumulated) so that no rounding error builds up over a
    long run.
    """

    period_ns: int
    ppm: float = 0.0
    phase_ns: int = 0
    # 1 + ppm*1e-6, or None for a perfect crystal (then integer arithmetic throughout);
    # derived once because every board calls tick_time and local_time on every tick.
    _rate: float | None = field(init=False, repr=False, compare=False, default=None)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_rate", None if self.ppm == 0.0 else 1.0 + self.ppm * 1e-6)

    def tick_time(self, n: int) -> int:
        """True (simulation) time of the board's tick n."""
        rate = self._rate
        if rate is None:
            return self.phase_ns + n * self.period_ns
        return self.phase_ns + round(n * self.period_ns / rate)

    def local_time(self, t_ns: int) -> int:
        """What the board's own clock reads at true time t (its counter times nominal period)."""
        rate = self._rate
        if rate is None:
            return t_ns - self.phase_ns
        return round((t_ns - self.phase_ns) * rate)
