"""`jog`: the shortest scenario that powers and moves the robot (for quick fault campaigns).

Boot, the operator's power-on button, servo on, a joint move of theta-1 by `JOG_RAD` and back,
servo off, power off: about 2.2 s of simulated time.
"""

from __future__ import annotations

from collections.abc import Generator
from typing import Any

import simpy

from firmware.commands import MoveJoint, ServoOff
from harness.scenarios import register
from harness.scenarios.base import Operator, Scenario
from harness.scenarios.steps import HOME_Q, power_up, run

JOG_RAD = 0.1
JOG_Q = (JOG_RAD, *HOME_Q[1:])


@register
class JogScenario(Scenario):
    name = "jog"
    summary = ("boot, operator power-on, a 0.1 rad theta-1 jog out and back, power off "
               "(about 2.2 s: quick fault campaigns)")
    phases = ("boot", "power_on", "jog_out", "jog_back", "power_off")
    observe_after_stop_s = 2.5  # the script has no recovery: a safe stop ends it
    duration_s = 2.2

    def script(self, op: Operator) -> Generator[simpy.Event, Any, None]:
        yield from power_up(op, settle_s=0.1)
        op.phase("jog_out")
        yield from run(op, MoveJoint(JOG_Q, speed_fraction=0.5), 3.0)
        op.phase("jog_back")
        yield from run(op, MoveJoint(HOME_Q, speed_fraction=0.5), 3.0)
        yield from run(op, ServoOff(), 2.0)
        op.phase("power_off")
        op.press_stop_button()
        yield from op.wait_event("relay_open", timeout_s=1.0)
        yield op.wait(0.1)

    def metrics(self, system: Any) -> dict[str, Any]:
        """End error (rad) of theta-1 against home, from the plant's true joint angle."""
        _, q0 = system.probes.series("truth.q0")
        return {"theta1_end_error_rad": float(abs(q0[-1] - HOME_Q[0]))}
