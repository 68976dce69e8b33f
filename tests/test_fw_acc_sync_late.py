"""The ACC's set-point timing when SYNC arrives late (a delayed or queued SYNC frame).

The PC sends SYNC_k and, after its compute time, the set-point for SYNC_k+1.  A SYNC held
back by more than that compute time arrives after the set-point meant for the SYNC after it.
Then the set-point comes late in the ACC's SYNC cycle; it must not be read as "very late,
catch up at once": that demanded a several times too steep slope, and the overshoot alternated
in sign from SYNC to SYNC and grew (the servo went unstable while milling)."""

from __future__ import annotations

import pytest
from test_fw_acc import T_PC, Sim


class LateSyncSim(Sim):
    """`Sim` whose SYNC frames arrive `delay_ns` late from `from_ns` on (set-points on time)."""

    def __init__(self, delay_ns: int, from_ns: int) -> None:
        super().__init__()
        self.delay_ns, self.from_ns = delay_ns, from_ns

    def sync_due(self) -> bool:
        t, d = self.t, self.delay_ns
        if t < self.from_ns:
            return t % T_PC == 0
        # From from_ns on every SYNC is sent d late, once (the one due at from_ns too).
        return t - d >= self.from_ns and (t - d) % T_PC == 0


@pytest.mark.parametrize("delay_ns", [0, 2_000_000, 5_000_000, 9_000_000])
def test_a_late_sync_leaves_the_ramp_tracked(delay_ns: int) -> None:
    """A ramp of 0.3 and -0.2 rad/s (the plan, independent of the firmware): with SYNC late
    by up to half a period the joints follow it within 1 mrad plus what the plan moves in the
    delay, and the DACs stay far from their limits, as with SYNC on time."""
    start = 20 * T_PC
    sim = LateSyncSim(delay_ns, start)
    sim.boot()

    def ramp(t: float) -> tuple[float, float]:
        return (max(0.0, t - 0.2) * 0.3, -max(0.0, t - 0.2) * 0.2)

    log = sim.run(2_000_000_000, ramp)
    after = [(t, q) for t, q in log if t > start + 10 * T_PC]
    assert after
    err = max(abs(q[0] - ramp(t * 1e-9)[0]) + abs(q[1] - ramp(t * 1e-9)[1]) for t, q in after)
    # The joints follow the plan, lagging it by at most the SYNC delay.
    assert err < 1e-3 + 0.5 * delay_ns * 1e-9
    # The DACs stay far from their limits after the delay starts.
    late = sim.dac_writes[len(sim.dac_writes) // 4:]
    assert max(abs(c) for _, c in late) * 10.0 / 32767 < 5.0
    assert sim.fw.ch[0].faults == 0 and sim.fw.ch[1].faults == 0
