"""Sampled-data model of the fcomply contact loop, written for the tests from the timing and
control law that docs/force-control.md states (not from the firmware's code).

One axis along the pressing direction, linearised about the contact's equilibrium:

* the PC, every T: reads the force sampled `force_age_s` before its tick,
  F_k = k_e x(t_k - age), and computes the next set-point S_k+1 = S_k - T G F_k;
* the set-point reaches the ACC `setpoint_delay_s` after the tick; the ACC interpolates from
  its reference there to S_k+1 at the next tick, with velocity feed-forward (the slope) and
  acceleration feed-forward (change of slope over T);
* the ACC's 1 kHz PID with those feed-forwards on a rigid mass, gains by pole placement
  m s^3 + Kd s^2 + Kp s + Ki = m (s + w)(s + w)^2 (bandwidth w, damping 1, integrator pole
  ratio 1), velocity from a first-order filtered difference;
* optionally a load spring on the servo (`load_ratio` = its stiffness over m w^2): the
  contact force the axis itself holds against;
* optionally a compliant wrist between the axis and the contact (`wrist_ratio`): a second
  servo of the same design (its own bandwidth `wrist_bandwidth_hz`, default the axis's), held
  at rest, whose yield along the pushing direction adds to the
  axis's position; `wrist_ratio` = k_e c^2 / (m_w w^2), with m_w the wrist's tip-referred mass
  (its inertia over the lever squared) and c the cosine between the push and the direction
  the wrist moves the tip.  Its integrator makes it rigid at rest, not within a tick.

Everything scales with the mass, so it is left at 1.  `onset_a` bisects on a = G k_e T for
the loop's growth (a decaying or growing response to a set-point perturbation).
"""

from __future__ import annotations

import math


def _response(a: float, *, T: float = 0.0182, bandwidth_hz: float = 8.0,
              force_age_s: float = 0.8e-3, setpoint_delay_s: float = 1.6e-3,
              servo_phase_s: float = 0.5e-3, load_ratio: float = 0.0,
              wrist_ratio: float = 0.0, wrist_bandwidth_hz: float | None = None,
              ticks: int = 260) -> list[float]:
    """|F_k| (normalised) per PC tick after a unit set-point step, at loop gain a."""
    w = 2.0 * math.pi * bandwidth_hz
    kp, ki, kd = 3.0 * w * w, w ** 3, 3.0 * w
    ww = 2.0 * math.pi * (wrist_bandwidth_hz or bandwidth_hz)  # the wrist's own servo design
    kpw, kiw, kdw = 3.0 * ww * ww, ww ** 3, 3.0 * ww
    kl = load_ratio * w * w
    kw = wrist_ratio * w * w
    y = vy = y_prev = vel_y = integ_y = u_y = 0.0  # the wrist's yield (tip units) and servo
    ts, h = 1e-3, 1e-4                  # servo period, plant sub-step
    beta = 1.0 - math.exp(-2.0 * math.pi * 200.0 * ts)
    x = v = 0.0                         # plant (the axis)
    pos_prev = vel = integ = u = 0.0    # servo state
    p0, t0, slope, a_ff = 0.0, 0.0, 0.0, 0.0
    s = 1.0                             # the set-point, perturbed
    k_e = 1.0                           # a = G k_e T: take k_e = 1, G = a / T
    g = a / T
    hist: list[tuple[float, float]] = []
    out: list[float] = []
    n_sub = round(T / h)
    next_servo = servo_phase_s
    for k in range(ticks):
        tk = k * T
        # the force the PC reads at this tick (sampled force_age_s before it)
        f = k_e * _interp(hist, tk - force_age_s, x + y)
        out.append(abs(f))
        s_next = s - T * g * f
        arrived = False
        for i in range(n_sub):
            t = tk + i * h
            if not arrived and t >= tk + setpoint_delay_s:
                arrived = True
                p_now = p0 + slope * (t - t0)
                new = (s_next - p_now) / (tk + T - t)
                a_ff = (new - slope) / T
                p0, t0, slope = p_now, t, new
            if t >= next_servo - 1e-12:
                next_servo += ts
                vel += beta * ((x - pos_prev) / ts - vel)
                pos_prev = x
                ref = p0 + slope * (t - t0)
                e = ref - x
                u = a_ff + kp * e + kd * (slope - vel) + ki * integ
                integ += e * ts
                vel_y += beta * ((y - y_prev) / ts - vel_y)
                y_prev = y
                u_y = -kpw * y - kdw * vel_y + kiw * integ_y
                integ_y -= y * ts
            v += h * (u - kl * (x + y))
            x += h * v
            vy += h * (u_y - kw * (x + y))
            y += h * vy
            hist.append((t + h, x + y))
        s = s_next
        if len(hist) > 4 * n_sub:
            del hist[: n_sub]
    return out


def _interp(hist: list[tuple[float, float]], t: float, default: float) -> float:
    """x at time t from the recorded (t, x) samples (h apart)."""
    if not hist or t >= hist[-1][0]:
        return default
    t_first = hist[0][0]
    if t <= t_first:
        return hist[0][1]
    h = hist[1][0] - t_first if len(hist) > 1 else 1.0
    i = min(len(hist) - 2, int((t - t_first) / h))
    (ta, xa), (tb, xb) = hist[i], hist[i + 1]
    return xa + (xb - xa) * (t - ta) / (tb - ta)


def grows(a: float, **kw) -> bool:
    """Does the response at loop gain a grow (the last 60 ticks' peak above the peak of
    ticks 60..120, after the first transient)?"""
    r = _response(a, **kw)
    return max(r[-60:]) > max(r[60:120])


def onset_a(lo: float = 0.05, hi: float = 2.5, iterations: int = 14, **kw) -> float:
    """The loop gain a = G k_e T at which the response starts to grow (bisection)."""
    assert not grows(lo, **kw) and grows(hi, **kw)
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        if grows(mid, **kw):
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi)
