"""Timing models of the PC's real-time loop: interrupt latency, periodic interference and
compute time (variation and overruns).

One mechanism: the latency of each tick is `latency_min_ns` plus a draw from the distribution
named by `latency_model` (a small registry, `LATENCY_MODELS`), plus `interference_ns` on every
`interference_every`-th tick (a periodic interrupt source: disk, display refresh ...).  The
handler's compute time is `compute_ns` plus a normal variation of `compute_std_ns` (clipped at
zero) plus, with probability `overrun_prob`, an extra `overrun_ns`.  Latency draws come from
one generator and compute draws from another, both spawned from the run's seed, so switching
on compute variation does not change the latency sequence.

May touch: nothing but its own numbers and the generators it is handed (no SimPy here).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

# name -> (generator, config) -> extra latency in ns (>= 0), beyond latency_min_ns
LatencyDraw = Callable[[np.random.Generator, "RtTimerConfig"], int]
LATENCY_MODELS: dict[str, LatencyDraw] = {}


def latency_model(name: str) -> Callable[[LatencyDraw], LatencyDraw]:
    """Register a latency distribution under `name` (`pc.rt.latency_model`)."""
    def deco(fn: LatencyDraw) -> LatencyDraw:
        LATENCY_MODELS[name] = fn
        return fn
    return deco


@latency_model("none")
def _none(_rng: np.random.Generator, _c: RtTimerConfig) -> int:
    """No extra latency: every tick is `latency_min_ns` late."""
    return 0


@latency_model("halfnormal")
def _halfnormal(rng: np.random.Generator, c: RtTimerConfig) -> int:
    """|N(0, latency_std_ns)|: the default, most ticks a little late, few much later."""
    # No draw at all for a zero scale: the default trace's random stream depends on it.
    return int(abs(rng.normal(0.0, c.latency_std_ns))) if c.latency_std_ns else 0


@latency_model("uniform")
def _uniform(rng: np.random.Generator, c: RtTimerConfig) -> int:
    """U[0, latency_width_ns): a bounded, flat jitter."""
    return int(rng.uniform(0.0, c.latency_width_ns)) if c.latency_width_ns else 0


@latency_model("normal")
def _normal(rng: np.random.Generator, c: RtTimerConfig) -> int:
    """N(latency_mean_ns, latency_std_ns) clipped at zero: a late loop with spread."""
    return max(0, int(rng.normal(c.latency_mean_ns, c.latency_std_ns)))


@latency_model("pareto")
def _pareto(rng: np.random.Generator, c: RtTimerConfig) -> int:
    """Heavy-tailed: latency_std_ns * Lomax(pareto_alpha); mean scale/(alpha-1), tail
    P(L > x) = (1 + x/scale)^-alpha (rare very late ticks, as under a busy OS)."""
    return int(c.latency_std_ns * rng.pareto(c.pareto_alpha)) if c.latency_std_ns else 0


@dataclass(frozen=True)
class RtTimerConfig:
    """Real-time loop timing of the PC (all times in ns).

    Tick latency = `latency_min_ns` + a draw of `latency_model` (see `LATENCY_MODELS`:
    none, halfnormal (scale `latency_std_ns`), uniform (width `latency_width_ns`), normal
    (`latency_mean_ns`, `latency_std_ns`), pareto (scale `latency_std_ns`, `pareto_alpha`))
    + `interference_ns` on ticks n with n % interference_every == interference_phase.
    The handler's frames leave the CPU at tick + latency + compute, except SYNC, which the
    timer ISR writes first; compute = `compute_ns` + N(0, `compute_std_ns`) (>= 0) + `overrun_ns`
    with probability `overrun_prob`.  A tick that arrives while the previous computation is
    still running waits for it (an overrun, reported)."""

    latency_model: str = "halfnormal"
    latency_min_ns: int = 5_000
    latency_std_ns: int = 20_000
    latency_mean_ns: int = 0
    latency_width_ns: int = 0
    pareto_alpha: float = 2.5
    interference_every: int = 0  # ticks; 0: no periodic interference
    interference_phase: int = 0
    interference_ns: int = 0
    compute_ns: int = 1_500_000
    compute_std_ns: int = 0
    overrun_prob: float = 0.0
    overrun_ns: int = 0

    def __post_init__(self) -> None:
        if self.latency_model not in LATENCY_MODELS:
            raise ValueError(f"latency_model: {self.latency_model!r} is not one of "
                             f"{', '.join(sorted(LATENCY_MODELS))}")
        for name in ("latency_min_ns", "latency_std_ns", "latency_mean_ns", "latency_width_ns",
                     "interference_ns", "compute_ns", "compute_std_ns", "overrun_ns"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name}: must be >= 0, got {getattr(self, name)}")
        if not self.pareto_alpha > 1.0:
            raise ValueError(f"pareto_alpha: must be > 1 (finite mean), got {self.pareto_alpha}")
        if self.interference_every < 0:
            raise ValueError("interference_every: must be >= 0 (0: off)")
        if self.interference_every and not 0 <= self.interference_phase < self.interference_every:
            raise ValueError("interference_phase: must be in [0, interference_every)")
        if not 0.0 <= self.overrun_prob <= 1.0:
            raise ValueError(f"overrun_prob: must be in [0, 1], got {self.overrun_prob}")


class RtTiming:
    """Draws of one run: `latency_ns(n)` for tick n, `compute_ns()` for each handler run."""

    __slots__ = ("cfg", "_draw", "_rng", "_crng", "_every", "_variable_compute")

    def __init__(self, cfg: RtTimerConfig, rng: np.random.Generator,
                 compute_rng: np.random.Generator) -> None:
        self.cfg = cfg
        self._draw = LATENCY_MODELS[cfg.latency_model]
        self._rng = rng
        self._crng = compute_rng
        self._every = cfg.interference_every
        self._variable_compute = bool(cfg.compute_std_ns or cfg.overrun_prob)

    def latency_ns(self, n: int) -> int:
        """Interrupt latency of tick n."""
        c = self.cfg
        t = c.latency_min_ns + self._draw(self._rng, c)
        if self._every and n % self._every == c.interference_phase:
            t += c.interference_ns
        return t

    def compute_ns(self) -> int:
        """Compute time of one run of the RT handler."""
        c = self.cfg
        if not self._variable_compute:
            return c.compute_ns
        t = c.compute_ns
        if c.compute_std_ns:
            t = max(0, t + int(self._crng.normal(0.0, c.compute_std_ns)))
        if c.overrun_prob and self._crng.random() < c.overrun_prob:
            t += c.overrun_ns
        return t
