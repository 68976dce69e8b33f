"""`loop`: the `move` procedure's moves, repeated until a simulated duration has passed.

Boot, power on, servo on once; then joint move to the start pose, the straight lines, joint
move home, again and again; servo off and power off at the end.  For soak runs
(`robodoc-emu soak`), where memory must stay flat over a simulated hour.
"""

from __future__ import annotations

from collections.abc import Generator
from dataclasses import dataclass
from typing import Any

import simpy

from emulator.clock import ns
from firmware.commands import MoveJoint, MoveLinear, ServoOff
from harness.scenarios import register
from harness.scenarios.base import Operator, Scenario
from harness.scenarios.move import HOME_Q, LINE_SPEED_M_S, LINES, SETTLE_S, START_Q
from harness.scenarios.steps import power_up


@dataclass(frozen=True)
class LoopParams:
    """`--set scenario.duration_s=S`: how long the moves repeat (simulated seconds)."""

    duration_s: float = 60.0

    def __post_init__(self) -> None:
        if not self.duration_s > 0:
            raise ValueError(f"duration_s must be > 0, got {self.duration_s}")


@register
class LoopScenario(Scenario):
    name = "loop"
    summary = ("the move scenario's moves repeated for duration_s of simulated time "
               "(default 60 s; robodoc-emu soak sets it); metric: loops completed")

    Params = LoopParams

    def __init__(self, params: LoopParams | None = None) -> None:
        super().__init__(params)
        self.duration_s = self.params.duration_s
        self.loops = 0

    def script(self, op: Operator) -> Generator[simpy.Event, Any, None]:
        end_ns = ns(self.duration_s)
        yield from power_up(op)
        while op.env.now < end_ns:
            op.phase(f"loop {self.loops}")
            op.command(MoveJoint(START_Q, speed_fraction=0.5))
            yield from op.wait_event("verb_done", timeout_s=30.0)
            for target in LINES:
                op.command(MoveLinear(target, speed_m_s=LINE_SPEED_M_S))
                yield from op.wait_event("verb_done", timeout_s=30.0)
                yield op.wait(SETTLE_S)
            op.command(MoveJoint(HOME_Q, speed_fraction=0.5))
            yield from op.wait_event("verb_done", timeout_s=30.0)
            self.loops += 1
        op.command(ServoOff())
        yield from op.wait_event("verb_done", timeout_s=5.0)
        op.press_stop_button()
        yield from op.wait_event("relay_open", timeout_s=1.0)

    def metrics(self, system: Any) -> dict[str, Any]:
        return {"loops": self.loops}
