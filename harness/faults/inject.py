"""The injector: arms each fault's trigger on a built system, applies and removes the fault at
its instants, and logs `fault_injected`, `fault_cleared` and `fault_detected` events.

A fault is detected by the first safety event after it acted that names it (its
`detected_by()`, or any of `SAFETY_EVENTS` if it names none); the detection latency is the time
from the fault's first action to that event.  Each fault draws its randomness from its own
stream, spawned from the run's `faults` stream in the order the faults are given.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from emulator.clock import NS_PER_S, ns
from emulator.probes import Event
from harness.faults.base import SAFETY_EVENTS, Fault, FaultContext, Match
from harness.faults.spec import FaultSpec

SOURCE = "faults"


@dataclass
class FaultRecord:
    """What happened to one fault in a run (summary.json's `faults` entries)."""

    index: int
    spec: FaultSpec
    injected_ns: int | None = None
    cleared_ns: int | None = None
    detected_ns: int | None = None
    detected_by: str | None = None

    @property
    def latency_s(self) -> float | None:
        if self.injected_ns is None or self.detected_ns is None:
            return None
        return (self.detected_ns - self.injected_ns) / NS_PER_S

    def as_json(self) -> dict[str, Any]:
        def s(t: int | None) -> float | None:
            return None if t is None else t / NS_PER_S

        return {"spec": self.spec.text(), "type": self.spec.type,
                "params": dict(self.spec.params), "trigger": self.spec.trigger.text(),
                "injected_at_s": s(self.injected_ns), "cleared_at_s": s(self.cleared_ns),
                "detected_at_s": s(self.detected_ns), "detected_by": self.detected_by,
                "detection_latency_s": self.latency_s}


class Injector:
    """Arms `specs` on `system` (call before the run starts)."""

    def __init__(self, system: Any, specs: tuple[FaultSpec, ...]) -> None:
        self.system = system
        self.records = [FaultRecord(i, s) for i, s in enumerate(specs)]
        self._faults: list[Fault] = [s.build() for s in specs]
        self._matches: list[tuple[Match, ...]] = [f.detected_by() for f in self._faults]
        rngs = system.rngs["faults"].spawn(len(specs)) if specs else []
        self._rngs = rngs
        self._phase_waits: dict[str, list[int]] = {}
        self._undo: dict[int, Callable[[], None]] = {}
        system.events.subscribers.append(self._on_event)
        for i, spec in enumerate(specs):
            self._arm(i, spec)

    # -- triggers ------------------------------------------------------------------------------
    def _arm(self, i: int, spec: FaultSpec) -> None:
        trig = spec.trigger
        if trig.phase is not None:
            self._phase_waits.setdefault(trig.phase, []).append(i)
        elif trig.frame_id is not None:
            self.system.bus.add_listener(_FrameCounter(trig.frame_id, trig.frame_n,
                                                       lambda: self._activate(i)))
        else:
            self._at(ns(trig.at_s or 0.0), i)

    def _at(self, t_ns: int, i: int) -> None:
        env = self.system.env
        ev = env.timeout(max(0, t_ns - env.now))
        ev.callbacks.append(lambda _ev: self._activate(i))

    def _on_event(self, ev: Event) -> None:
        if ev.source == SOURCE:
            return
        if ev.kind == "phase":
            for i in self._phase_waits.pop(ev.details.get("name"), []):
                self._at(ev.t_ns + ns(self.records[i].spec.trigger.offset_s), i)
            return
        for rec, matches in zip(self.records, self._matches, strict=True):
            if rec.injected_ns is None or rec.detected_ns is not None:
                continue
            if (any(m.matches(ev.kind, ev.details) for m in matches) if matches
                    else ev.kind in SAFETY_EVENTS):
                rec.detected_ns = ev.t_ns
                rec.detected_by = f"{ev.source}.{ev.kind}"
                self._log("fault_detected", rec, by=rec.detected_by,
                          latency_s=rec.latency_s)

    # -- activity ------------------------------------------------------------------------------
    def _activate(self, i: int) -> None:
        rec = self.records[i]
        if rec.injected_ns is not None:
            return
        env = self.system.env
        for_s = rec.spec.trigger.for_s
        until = None if for_s is None else env.now + ns(for_s)
        rec.injected_ns = env.now
        self._log("fault_injected", rec, params=dict(rec.spec.params),
                  trigger=rec.spec.trigger.text())
        self._undo[i] = self._faults[i].start(FaultContext(self.system, self._rngs[i], until))
        if until is not None:
            ev = env.timeout(until - env.now)
            ev.callbacks.append(lambda _ev: self._clear(i))

    def _clear(self, i: int) -> None:
        undo = self._undo.pop(i, None)
        if undo is not None:
            undo()
            rec = self.records[i]
            rec.cleared_ns = self.system.env.now
            self._log("fault_cleared", rec)

    def _log(self, kind: str, rec: FaultRecord, **details: Any) -> None:
        self.system.events.add(self.system.env.now, SOURCE, kind,
                               {"fault": rec.spec.type, "index": rec.index, **details})


class _FrameCounter:
    """Bus listener: calls `fire` at the end of the n-th frame with `can_id`."""

    def __init__(self, can_id: int, n: int, fire: Callable[[], None]) -> None:
        self.can_id = can_id
        self.left = n
        self.fire = fire

    def __call__(self, msg: Any) -> None:
        if self.left <= 0 or msg.is_error_frame or msg.arbitration_id != self.can_id:
            return
        self.left -= 1
        if self.left == 0:
            self.fire()
