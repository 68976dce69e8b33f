"""The ACC's set-point timing when SYNC arrives late (a delayed or queued SYNC frame).

The PC sends SYNC_k and, after its compute time, the set-point for SYNC_k+1.  A SYNC held
back by more than that compute time arrives after the set-point meant for the SYNC after it.
Then the set-point comes late in the ACC's SYNC cycle; it must not be read as "very late,
catch up at once": that demanded a several times too steep slope, and the overshoot alternated
in sign from SYNC to SYNC and grew (the servo went unstable while milling)."""

from __future__ import annotations

import pytest
from test_fw_acc import T_PC, Sim

from firmware import canmatrix as cm


class LateSyncSim(Sim):
    """`Sim` whose SYNC frames arrive `delay_ns` late from `from_ns` on (set-points on time)."""

    def __init__(self, delay_ns: int, from_ns: int) -> None:
        super().__init__()
        self.delay_ns, self.from_ns = delay_ns, from_ns

    def run(self, until_ns, setpoint=None, dt_ns=100_000):
        log = []
        while self.t < until_ns:
            self.t += dt_ns
            for i in range(2):
                u = self.kt[i] * self.volts[i] if (self.amp[i] and self.power) else 0.0
                self.v[i] += u / self.J[i] * dt_ns * 1e-9
                self.q[i] += self.v[i] * dt_ns * 1e-9
            if (self.t - 300_000) % 1_000_000 == 0:
                self.fw.on_tick()
            late = self.delay_ns if self.t >= self.from_ns + self.delay_ns else 0
            if (self.t - late) % T_PC == 0:
                self.fw.on_frame(cm.SYNC_ID, bytes([1]))
                log.append((self.t, tuple(self.q), tuple(self.volts)))
            if setpoint is not None and self.t % T_PC == 1_500_000:
                k = self.t // T_PC
                q0, q1 = setpoint((k + 1) * T_PC * 1e-9)
                self.frame("ACC1_SETPOINT", round(q0 / 1e-6), round(q1 / 1e-6))
        return log


@pytest.mark.parametrize("delay_ns", [0, 2_000_000, 5_000_000, 9_000_000])
def test_a_late_sync_leaves_the_ramp_tracked(delay_ns: int) -> None:
    """A ramp of 0.3 and -0.2 rad/s (the plan, independent of the firmware): with SYNC late
    by up to half a period the joints follow it within 1 mrad and the DACs stay far from
    their limits, as with SYNC on time."""
    start = 20 * T_PC
    sim = LateSyncSim(delay_ns, start)
    sim.boot()

    def ramp(t: float) -> tuple[float, float]:
        return (max(0.0, t - 0.2) * 0.3, -max(0.0, t - 0.2) * 0.2)

    log = sim.run(2_000_000_000, ramp)
    after = [(t, q, v) for t, q, v in log if t > start + 10 * T_PC]
    assert after
    err = max(abs(q[0] - ramp(t * 1e-9)[0]) + abs(q[1] - ramp(t * 1e-9)[1])
              for t, q, _ in after)
    # The joints follow the plan, lagging it by at most the SYNC delay.
    assert err < 1e-3 + 0.5 * delay_ns * 1e-9
    assert max(abs(x) for _, _, v in after for x in v) < 5.0
    assert sim.fw.ch[0].faults == 0 and sim.fw.ch[1].faults == 0
