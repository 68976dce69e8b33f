"""`jog`: the shortest scenario that powers and moves the robot (for quick fault campaigns).

Boot, the operator's power-on button, servo on, a joint move of theta-1 by `JOG_RAD` and back,
servo off, power off: about 2.2 s of simulated time.
"""

from __future__ import annotations

import math
from collections.abc import Generator
from typing import Any

import simpy

from firmware.commands import MoveJoint, ServoOff, ServoOn
from harness.scenarios import register
from harness.scenarios.base import Operator, Scenario

HOME_Q = (0.0, math.pi / 2, 0.45, 0.0, 0.0)
JOG_RAD = 0.1
JOG_Q = (JOG_RAD, *HOME_Q[1:])


@register
class JogScenario(Scenario):
    name = "jog"
    summary = ("boot, operator power-on, a 0.1 rad theta-1 jog out and back, power off "
               "(about 2.2 s: quick fault campaigns)")
    phases = ("boot", "power_on", "jog_out", "jog_back", "power_off")
    duration_s = 2.2

    def script(self, op: Operator) -> Generator[simpy.Event, Any, None]:
        op.phase("boot")
        yield from op.wait_event("nmt_start", timeout_s=5.0)
        yield op.wait(0.1)
        op.phase("power_on")
        op.press_power_button()
        yield from op.wait_event("power_on", timeout_s=1.0)
        op.command(ServoOn())
        yield from op.wait_event("verb_done", timeout_s=2.0)
        op.phase("jog_out")
        op.command(MoveJoint(JOG_Q, speed_fraction=0.5))
        yield from op.wait_event("verb_done", timeout_s=3.0)
        op.phase("jog_back")
        op.command(MoveJoint(HOME_Q, speed_fraction=0.5))
        yield from op.wait_event("verb_done", timeout_s=3.0)
        op.command(ServoOff())
        yield from op.wait_event("verb_done", timeout_s=2.0)
        op.phase("power_off")
        op.press_stop_button()
        yield from op.wait_event("relay_open", timeout_s=1.0)
        yield op.wait(0.1)

    def metrics(self, system: Any) -> dict[str, Any]:
        """End error (rad) of theta-1 against home, from the plant's true joint angle."""
        _, q0 = system.probes.series("truth.q0")
        return {"theta1_end_error_rad": float(abs(q0[-1] - HOME_Q[0]))}
