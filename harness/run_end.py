"""Ending a run early once the robot has stopped for good (for scenarios without recovery).

A fault that stops the robot leaves a script waiting for a `verb_done` that never comes, until
its timeouts run out: tens of seconds of simulated time that tell the oracles nothing more.
For a scenario that declares `observe_after_stop_s`, the run ends that long after the first
stop the wires show:
- the motor power rail dropped without the operator's power-off press (a safe stop), or
- every joint amplifier's enable line went low while the operator had not typed ServoOff
  (a controlled stop by the controller).
The wait gives the oracles the stop and the arm coming to rest.  Only wires and the
operator's own actions are watched, never a firmware variable; the verdict stays the oracles'.
"""

from __future__ import annotations

from typing import Any

import simpy

from emulator.clock import NS_PER_S, ns
from firmware import canmatrix as cm


def end_after_stop(system: Any, observe_s: float | None) -> simpy.Event:
    """An event that fires `observe_s` after the first stop (never with None); its value says
    why the run ended."""
    env = system.env
    ended = env.event()
    if observe_s is None:
        return ended
    window = system.cfg.relay.open_delay_ns + 1_000_000
    state = {"press": None, "servo_off": False, "armed": False}
    enabled: dict[tuple[int, int], bool] = {}

    def arm(what: str) -> None:
        if state["armed"]:
            return
        state["armed"] = True
        why = (f"run ended {observe_s:g} s after {what} at t={env.now / NS_PER_S:.3f} s "
               "(the scenario does not recover from a stop)")
        timer = env.timeout(ns(observe_s))
        timer.callbacks.append(lambda _e: ended.succeed(why) if not ended.triggered else None)

    def on_event(ev: Any) -> None:
        if ev.source == "operator.stop":
            state["press"] = ev.t_ns
        elif ev.kind == "command" and ev.source == "operator":
            state["servo_off"] = ev.details.get("command") == "ServoOff" or (
                state["servo_off"] and ev.details.get("command") != "ServoOn")
        elif ev.kind == "relay_open" and ev.source == "relay":
            press = state["press"]
            if press is None or ev.t_ns - press > window:
                arm("the rail dropped without the operator")

    def watch(acc: Any, i: int) -> None:
        joints = [ch for ch, (_n, kind) in enumerate(cm.ACC_CHANNELS[acc_nodes[i]])
                  if kind != "rpm"]

        def amp_enable(ch: int, on: bool) -> None:  # the enable wire, observed once driven
            if ch in joints:
                was_on = any(enabled.values())
                enabled[(i, ch)] = bool(on)
                if was_on and not on and not state["servo_off"] and not any(enabled.values()):
                    arm("every amplifier was disabled without the operator")

        acc.amp_enable_taps.append(amp_enable)

    from emulator.system import ACC_NODES as acc_nodes

    for i, acc in enumerate(system.accs):
        watch(acc, i)
    system.events.subscribers.append(on_event)
    return ended
