"""Force-controlled velocity by time warping (paper sections 5.1-5.3).

The planner sets a move up as usual (`firmware.trajectory`); the real-time loop evaluates the
move's phase equations at the warped time t - D(F(t)) instead of t, where D accumulates once per
period the rate

    dD/dt = exp(-R (MaxForce - F))        F <= MaxForce (F is clipped there: dD/dt = 1 stops)

with D(F(0)) = 0.  The force fed to it may fall by at most Q per second (dF/dt >= -Q), so that
a sudden drop of drag (leaving hard bone) cannot accelerate the tool faster than the robot can.
`TimeWarp.step` is that loop body: it returns how far the warped time advances this period,
which is never negative (the tool never moves backwards along its path).

R and Q follow from five system parameters (`WarpLimits`), and so do the velocity and
deceleration the loop may request; `derive_gains` computes them, `docs/milling.md` derives them.
The stiffness at the tool depends on the direction of motion (the arm is far stiffer along its
vertical axis than across it): `stiffness_along` gives the one a straight move along a
direction sees, from the diagonal stiffness in the base frame, so each segment of a path gets
its own gains.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class WarpLimits:
    """The five system parameters of the time warp.

    max_force_n              MaxForce: the force the cut must not exceed
    tool_stiffness_n_per_m   stiffness seen at the tool point along the motion (tool, sensor,
                             servos and arm in series; `stiffness_along`)
    period_s                 force update period (the RT loop reads one force block per tick)
    v_max_m_s                the velocity the user asks for along the path
    a_max_m_s2               the deceleration (and acceleration) the robot may use on the path
    """

    max_force_n: float
    tool_stiffness_n_per_m: float
    period_s: float
    v_max_m_s: float
    a_max_m_s2: float

    def __post_init__(self) -> None:
        for name in ("max_force_n", "tool_stiffness_n_per_m", "period_s", "v_max_m_s",
                     "a_max_m_s2"):
            value = getattr(self, name)
            if not (value > 0.0 and math.isfinite(value)):
                raise ValueError(f"{name}: must be a positive number, got {value!r}")


@dataclass(frozen=True)
class WarpGains:
    """What `derive_gains` makes of `WarpLimits`.

    v_m_s, a_m_s2   the velocity and acceleration the move is planned with (requested ones
                    limited for stability)
    r_per_n         R of dD/dt = exp(-R (MaxForce - F))
    q_n_per_s       Q of dF/dt >= -Q
    eps             exp(-R MaxForce): dD/dt at zero force (free space runs at (1 - eps) v)
    """

    v_m_s: float
    a_m_s2: float
    r_per_n: float
    q_n_per_s: float
    eps: float


def derive_gains(lim: WarpLimits) -> WarpGains:
    """R, Q and the admissible velocity and deceleration (docs/milling.md, "Deriving R and Q").

    1. Against a rigid obstacle the force grows by k v T per period.  The loop maps
       e = MaxForce - F to e' = e - k T v (1 - exp(-R e)); e' >= 0 for every e >= 0 (the force
       never overshoots MaxForce) exactly when k v R T <= 1.  The largest such R is taken: it
       slows the tool least at low force.  R = 1 / (k v T).
    2. MaxForce must lie on the exponential's knee: R MaxForce >= 1 (eps <= 1/e), else the
       tool crawls in free space.  With 1: v <= MaxForce / (k T).
    3. The path speed is v (1 - u), u = exp(-R e); against the obstacle dF/dt = k v (1 - u), so
       the warp decelerates the tool at k v^2 R u (1 - u) <= k v^2 R / 4 = v / (4 T), which
       the robot must supply: v <= 4 a T.
    4. A force falling at Q accelerates the tool by at most v R Q; Q = a / (v R) = a k T.
    """
    k, t = lim.tool_stiffness_n_per_m, lim.period_s
    v = min(lim.v_max_m_s, lim.max_force_n / (k * t), 4.0 * lim.a_max_m_s2 * t)
    a = lim.a_max_m_s2
    r = 1.0 / (k * v * t)
    q = a / (v * r)
    return WarpGains(v_m_s=v, a_m_s2=a, r_per_n=r, q_n_per_s=q,
                     eps=math.exp(-r * lim.max_force_n))


def stiffness_along(stiffness_n_per_m: tuple[float, float, float],
                    direction: tuple[float, float, float]) -> float:
    """The stiffness k of the derivation for a move along `direction` (any non-zero vector),
    with the diagonal stiffness (kx, ky, kz) at the tool in the base frame: |K d| for the unit
    direction d.  Held fast by a rigid obstacle, the tool's commanded point advancing by s along
    d is resisted by the force K d s, whose magnitude is what the warp reads (docs/milling.md,
    "A stiffness per direction").  A zero direction gets the stiffest axis."""
    n = math.sqrt(sum(c * c for c in direction))
    if n < 1e-12:
        return max(stiffness_n_per_m)
    return math.sqrt(sum((k * c / n) ** 2 for k, c in zip(stiffness_n_per_m, direction,
                                                          strict=True)))


class TimeWarp:
    """The warp's state in the RT loop: delay D, the slope-limited force, the warped time.

    `step(force_n)` once per period with the force magnitude read this period; it returns the
    increment of the warped time, dt - dD, in [0, dt].  `enabled=False` gives plain time (the
    constant feed), through the same code path.  `gains` may be replaced between two moves
    (at rest), as the `mill` verb does per segment; D, the limited force and the warped time
    carry on.
    """

    def __init__(self, gains: WarpGains, max_force_n: float, period_s: float,
                 enabled: bool = True) -> None:
        self.gains = gains
        self.max_force_n = max_force_n
        self.period_s = period_s
        self.enabled = enabled
        self.delay_s = 0.0            # D(F(t)), D(F(0)) = 0
        self.time_s = 0.0             # t
        self.warped_s = 0.0           # t - D(F(t)), summed itself so it never decreases
        self.force_n: float | None = None  # F after the dF/dt >= -Q limit
        self.rate = 0.0               # dD/dt of the last period

    def limited_force(self, force_n: float) -> float:
        """The measured force with its rate of decrease limited to Q (a rise passes at once)."""
        if self.force_n is None:
            return force_n
        floor = self.force_n - self.gains.q_n_per_s * self.period_s
        return force_n if force_n > floor else floor

    def step(self, force_n: float) -> float:
        """One period: limit the force, accumulate D, return the warped-time increment (s)."""
        dt = self.period_s
        f = self.limited_force(max(force_n, 0.0))
        self.force_n = f
        self.time_s += dt
        if self.enabled:
            f = min(f, self.max_force_n)
            self.rate = math.exp(-self.gains.r_per_n * (self.max_force_n - f))
        else:
            self.rate = 0.0
        self.delay_s += self.rate * dt
        step = dt * (1.0 - self.rate)
        self.warped_s += step
        return step
