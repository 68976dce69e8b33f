"""Steps most scenarios share: bring the robot up, move, search, shut down.

Each is a generator for `yield from` inside a scenario script.  `StepFailed` carries the PC's
report when a command did not do its job; scripts catch it, record it and shut down.
"""

from __future__ import annotations

import math
from collections.abc import Generator
from typing import Any

import simpy

from emulator.probes import Event
from firmware.commands import GuardedMove, MoveJoint, MoveLinear, ServoOff, ServoOn
from firmware.milling import MillCavity
from harness.scenarios.base import Operator

HOME_Q = (0.0, math.pi / 2, 0.45, 0.0, 0.0)


class StepFailed(Exception):
    """A command ended in verb_failed or command_rejected."""

    def __init__(self, command: Any, event: Event) -> None:
        super().__init__(f"{type(command).__name__}: {event.kind}: "
                         f"{event.details.get('reason', '')}")
        self.event = event


def run(op: Operator, cmd: Any, timeout_s: float = 60.0) -> Generator[simpy.Event, Any, Event]:
    """Command and wait; StepFailed unless the verb finished its job."""
    ev = yield from op.do(cmd, timeout_s)
    if ev.kind != "verb_done":
        raise StepFailed(cmd, ev)
    return ev


def power_up(op: Operator, settle_s: float = 0.2) -> Generator[simpy.Event, Any, None]:
    """Boot, `settle_s` after the NMT start, the operator's power button, servo on."""
    op.phase("boot")
    yield from op.wait_event("nmt_start", timeout_s=5.0)
    yield op.wait(settle_s)
    op.phase("power_on")
    op.press_power_button()
    yield from op.wait_event("power_on", timeout_s=1.0)
    yield from run(op, ServoOn(), 5.0)


def move_to(op: Operator, pose: tuple[float, ...], speed_m_s: float = 0.05
            ) -> Generator[simpy.Event, Any, None]:
    """Straight line of the tool point to pose (x, y, z, yaw, pitch)."""
    yield from run(op, MoveLinear(tuple(pose), speed_m_s=speed_m_s), 60.0)


SETTLE_S = 0.3  # the tool settles over the cavity before the mill verb tares the force


def approach_and_mill(op: Operator, cmd: MillCavity, start_m: tuple[float, float, float],
                      speed_m_s: float) -> Generator[simpy.Event, Any, None]:
    """Straight line through air to the cut path's start `start_m` (base frame, where the
    PC's registration puts it), settle, mill (`cmd`), and back up 3 cm; StepFailed if a
    command did not do its job."""
    op.phase("approach")
    yield from move_to(op, (*start_m, cmd.yaw_rad, 0.0), speed_m_s)
    yield op.wait(SETTLE_S)
    op.phase("mill")
    yield from run(op, cmd, 1800.0)
    op.phase("retract")
    yield from move_to(op, (start_m[0], start_m[1], start_m[2] + 0.03, cmd.yaw_rad, 0.0),
                       speed_m_s)


def shut_down(op: Operator, retreat: bool = True, home_speed_fraction: float = 0.5
              ) -> Generator[simpy.Event, Any, None]:
    """Up 3 cm first (a guarded move, so a tool left in a socket or against a surface comes
    out along the vertical before any joint move; `retreat=False` when the tool is known to be
    clear in the air), joint move home at `home_speed_fraction` of the joints' limits, servo
    off, the operator's stop button.  Moves may be refused (servo off after a fault): power
    down regardless."""
    if retreat:
        op.phase("retreat")
        yield from op.do(GuardedMove((0.0, 0.0, 1.0), 0.01, 20.0, 0.03), 10.0)
    op.phase("home")
    ev = yield from op.do(MoveJoint(HOME_Q, speed_fraction=home_speed_fraction), 60.0)
    del ev  # home may be refused (servo off after a fault): power down regardless
    yield from op.do(ServoOff(), 5.0)
    op.phase("power_off")
    op.press_stop_button()
    yield from op.wait_event("relay_open", timeout_s=1.0)
    yield op.wait(0.2)


def reports(system: Any, kind: str) -> list[dict[str, Any]]:
    """Details of the PC's reports of one kind, in order (what its console showed)."""
    return [e.details for e in system.events.events if e.kind == kind and e.source == "PC"]


def failures(system: Any) -> list[str]:
    """Reasons of every failed or rejected command (empty when all went well)."""
    return [f"{e.kind}: {e.details.get('verb') or e.details.get('command')}: "
            f"{e.details.get('reason', '')}" for e in system.events.events
            if e.kind in ("verb_failed", "command_rejected") and e.source == "PC"]
