"""Steps most scenarios share: bring the robot up, move, search, shut down.

Each is a generator for `yield from` inside a scenario script.  `StepFailed` carries the PC's
report when a command did not do its job (failed, rejected, or interrupted by a force pause
the operator did not recover); scripts catch it, record it and shut down.
"""

from __future__ import annotations

import math
from collections.abc import Generator
from typing import Any

import simpy

from emulator.probes import Event
from firmware.commands import ClearPause, GuardedMove, MoveJoint, MoveLinear, ServoOff, ServoOn
from firmware.milling import MillCavity
from firmware.recovery import Recover
from harness.scenarios.base import Operator

HOME_Q = (0.0, math.pi / 2, 0.45, 0.0, 0.0)


class StepFailed(Exception):
    """A command ended in verb_failed, command_rejected or an unrecovered force pause."""

    def __init__(self, command: Any, event: Event) -> None:
        super().__init__(f"{type(command).__name__}: {event.kind}: "
                         f"{event.details.get('reason', '')}")
        self.event = event


def run(op: Operator, cmd: Any, timeout_s: float = 60.0) -> Generator[simpy.Event, Any, Event]:
    """Command and wait; StepFailed unless the verb finished its job.  A force pause of the
    command is recovered up to `op.pause_recoveries` times (`recover_pause`); then the
    recovery's end (the `recover` verb that resumed the command, or the command typed again,
    done) is the step's."""
    ev = yield from op.do(cmd, timeout_s)
    for _ in range(op.pause_recoveries):
        if ev.kind != "pause":
            break
        ev = yield from recover_pause(op, cmd, ev, timeout_s)
    if ev.kind == "pause":
        # The operator gives the step up (the console shows no failure of it: the PC only
        # paused); the run's failures list it.
        op.system.events.add(op.env.now, "operator", "step_abandoned", {
            "command": type(cmd).__name__, "reason": f"force pause of {ev.details['force_n']:.1f}"
            f" N not recovered ({op.pause_recoveries} recoveries)"})
    if ev.kind != "verb_done":
        raise StepFailed(cmd, ev)
    return ev


BACKOFF_MARGIN_S = 2.0  # beyond the back-off's longest travel at its speed
CLEAR_AWAY_S = 0.3  # the surgeon's hands out of the work cell before `Recover`


def recover_pause(op: Operator, cmd: Any, pause: Event, timeout_s: float = 60.0
                  ) -> Generator[simpy.Event, Any, Event]:
    """The surgeon's recovery of command `cmd` paused by `pause` (paper 2.0, kind 1: the
    problem corrected where the robot stands, the motion continued): wait until the console
    shows the PC's automatic back-off ended, take away what is in the robot's way
    (`Operator.clear_away`), then `Recover(1)` when the PC reported the motion interrupted
    (it returns to the interruption point and continues), else (the command dropped from the
    queue before it started, or not a motion) `ClearPause` and the command typed again.
    Returns the end as `Operator.do` does (done, failed, rejected, or the next pause); a
    back-off aborted by a fault or a power loss returns its `verb_abort` (no recovery in the
    fault state).  After a back-off that failed the PC refuses to clear a pause still pressed
    on: the `Recover` or `ClearPause` is refused."""
    since = [e for e in op.system.events.events if e.t_ns >= pause.t_ns and e.source == "PC"]
    end = next((e for e in since if _backoff_end(e)), None)
    rc = op.system.cfg.pc.firmware.recovery
    backoff_s = rc.backoff_max_m / rc.backoff_speed_m_s + BACKOFF_MARGIN_S
    while end is None:
        ev = yield from op.wait_event(("backoff_done", "backoff_failed", "backoff_skipped",
                                       "verb_abort"), "PC", backoff_s)
        end = ev if _backoff_end(ev) else None
    if end.kind == "verb_abort":
        return end
    interrupted = any(e.kind == "motion_interrupted" and e.t_ns == pause.t_ns for e in since)
    op.clear_away()
    yield op.wait(CLEAR_AWAY_S)
    if interrupted:
        return (yield from op.do(Recover(1), timeout_s))
    ev = yield from op.do(ClearPause(), 5.0)
    if ev.kind != "verb_done":
        return ev
    return (yield from op.do(cmd, timeout_s))


def _backoff_end(ev: Event) -> bool:
    """The PC's report that its automatic back-off after a pause ended (or never started)."""
    return ev.source == "PC" and (
        ev.kind in ("backoff_done", "backoff_failed", "backoff_skipped")
        or (ev.kind == "verb_abort" and ev.details.get("verb") == "back_off"))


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
    down regardless.  A force pause left pending is cleared first (`ClearPause`); if the PC
    refuses (the force still above the pause threshold) the robot is not moved: servo off
    and power off where it stands."""
    if retreat and (yield from _unpaused(op)):
        op.phase("retreat")
        yield from op.do(GuardedMove((0.0, 0.0, 1.0), 0.01, 20.0, 0.03), 10.0)
    if (yield from _unpaused(op)):
        op.phase("home")
        ev = yield from op.do(MoveJoint(HOME_Q, speed_fraction=home_speed_fraction), 60.0)
        del ev  # home may be refused (servo off after a fault): power down regardless
    yield from op.do(ServoOff(), 5.0)
    op.phase("power_off")
    op.press_stop_button()
    yield from op.wait_event("relay_open", timeout_s=1.0)
    yield op.wait(0.2)


def _unpaused(op: Operator) -> Generator[simpy.Event, Any, bool]:
    """True when the PC takes motions: no pause pending, or the operator's `ClearPause` went
    through (refused while the force still presses above the pause threshold)."""
    if not pause_pending(op.system):
        return True
    ev = yield from op.do(ClearPause(), 5.0)
    return ev.kind == "verb_done"


def pause_pending(system: Any) -> bool:
    """True if the PC's console shows a force pause the operator has not dealt with: its last
    `pause` report came after the last pause cleared by `ClearPause` or a recovery started
    (the automatic back-off clears the SP's flag but leaves the PC paused)."""
    last_pause = last_clear = -1
    for e in system.events.events:
        if e.source != "PC":
            continue
        if e.kind == "pause":
            last_pause = e.t_ns
        elif ((e.kind == "verb_done" and e.details.get("verb") == "clear_pause")
              or (e.kind == "verb_start" and e.details.get("verb") == "recover")):
            last_clear = e.t_ns
    return last_pause > last_clear


def reports(system: Any, kind: str) -> list[dict[str, Any]]:
    """Details of the PC's reports of one kind, in order (what its console showed)."""
    return [e.details for e in system.events.events if e.kind == kind and e.source == "PC"]


def failures(system: Any) -> list[str]:
    """Reasons of every failed or rejected command, and of every step the operator gave up
    after a force pause (empty when all went well).  A command the PC dropped because it
    paused is not listed by its rejection: the pause decides, recovered (the command typed
    again) or given up (`step_abandoned`)."""
    return [f"{e.kind}: {e.details.get('verb') or e.details.get('command')}: "
            f"{e.details.get('reason', '')}" for e in system.events.events
            if (e.source == "PC" and (e.kind == "verb_failed" or (
                e.kind == "command_rejected" and e.details.get("reason") != "paused")))
            or (e.kind == "step_abandoned" and e.source == "operator")]
