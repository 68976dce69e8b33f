"""Fault specifications: `TYPE[:param=value,...][@TRIGGER]`, as `--fault` and campaigns write them.

TRIGGER is one of
    t=SECONDS            (or just SECONDS) at that simulated time
    phase=NAME[+SECONDS] when the scenario marks phase NAME (plus an optional delay)
    frame=ID[#N]         at the end of the N-th frame (default the first) with that CAN id
followed by an optional `,for=SECONDS`: the fault acts that long, then goes away (default:
permanent).  Without `@TRIGGER` the fault acts from t = 0.  Example:
`encoder.offset:axis=z,which=redundant,counts=400@phase=lines+0.5,for=2`.

A scenario that declares its phases (`move`, `jog`, `mill`,
`contact-hold`, `full`) refuses a phase trigger naming a phase it never marks (exit 2, with
the list), so a misspelt phase cannot leave a fault silently uninjected.  `full` marks `boot`,
`power_on`, `identify_tool`, `pinN_extender|socket|seat|accepted|refused` (N = 1-3),
`register`, `calibration_check_0..2`, `calibration_check_passed|failed`, `tool_change`,
`approach`, `mill`, `retract`, `retreat`, `home`, `power_off`, and a `stopped_...` phase
when the procedure stops early.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from harness.config import convert
from harness.errors import UsageError
from harness.faults import get
from harness.faults.base import Fault


@dataclass(frozen=True)
class Trigger:
    """When a fault starts acting and for how long."""

    at_s: float | None = None  # a time trigger, simulated seconds
    phase: str | None = None  # a phase trigger: the scenario phase's name ...
    offset_s: float = 0.0  # ... plus this delay
    frame_id: int | None = None  # a frame trigger: the CAN id ...
    frame_n: int = 1  # ... and which occurrence of it (1 = the first)
    for_s: float | None = None  # duration of the activity; None = permanent

    def text(self) -> str:
        if self.phase is not None:
            when = f"phase={self.phase}" + (f"+{self.offset_s:g}" if self.offset_s else "")
        elif self.frame_id is not None:
            when = f"frame=0x{self.frame_id:03X}#{self.frame_n}"
        else:
            when = f"t={self.at_s or 0.0:g}"
        return when + (f",for={self.for_s:g}" if self.for_s is not None else "")


@dataclass(frozen=True)
class FaultSpec:
    """A parsed, validated fault: its type, its parameters (converted) and its trigger."""

    type: str
    params: tuple[tuple[str, Any], ...]
    trigger: Trigger

    def build(self) -> Fault:
        return get(self.type)(**dict(self.params))

    def text(self) -> str:
        """The canonical spec string (parses back to an equal FaultSpec)."""
        p = ",".join(f"{k}={_fmt(v)}" for k, v in self.params)
        return f"{self.type}{':' + p if p else ''}@{self.trigger.text()}"


def _fmt(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def _seconds(where: str, key: str, value: str, allow_zero: bool = True) -> float:
    try:
        s = float(value)
    except ValueError:
        raise UsageError(f"{where}: {key} must be a number of seconds, got {value!r}") from None
    if not math.isfinite(s) or s < 0 or (s == 0 and not allow_zero):
        raise UsageError(f"{where}: {key} must be {'>=' if allow_zero else '>'} 0 s, "
                         f"got {value!r}")
    return s


def parse_trigger(text: str, where: str) -> Trigger:
    """`t=2.5`, `2.5`, `phase=lines+0.3`, `frame=0x181#5`, each with an optional `,for=S`."""
    items = [i.strip() for i in text.split(",")]
    if not items or not items[0]:
        raise UsageError(f"{where}: empty trigger after '@'")
    first, rest = items[0], items[1:]
    key, sep, value = first.partition("=")
    if not sep:
        key, value = "t", first
    key = key.strip()
    value = value.strip()
    kw: dict[str, Any] = {}
    if key == "t":
        kw["at_s"] = _seconds(where, "trigger t", value)
    elif key == "phase":
        name, plus, delay = value.partition("+")
        if not name.strip():
            raise UsageError(f"{where}: trigger phase needs a phase name")
        kw["phase"] = name.strip()
        if plus:
            kw["offset_s"] = _seconds(where, "trigger phase delay", delay)
    elif key == "frame":
        ident, hash_, nth = value.partition("#")
        try:
            kw["frame_id"] = int(ident, 0)
        except ValueError:
            raise UsageError(f"{where}: trigger frame id must be an integer (e.g. 0x181), "
                             f"got {ident!r}") from None
        if not 0 <= kw["frame_id"] <= 0x7FF:
            raise UsageError(f"{where}: trigger frame id {ident} is not an 11-bit CAN id")
        if hash_:
            try:
                kw["frame_n"] = int(nth)
            except ValueError:
                raise UsageError(f"{where}: trigger frame count must be an integer, "
                                 f"got {nth!r}") from None
            if kw["frame_n"] < 1:
                raise UsageError(f"{where}: trigger frame count must be >= 1")
    else:
        raise UsageError(f"{where}: unknown trigger {key!r} (t=, phase= or frame=)")
    for item in rest:
        k, sep, v = item.partition("=")
        if k.strip() != "for" or not sep:
            raise UsageError(f"{where}: unknown trigger option {item!r} (only for=SECONDS)")
        kw["for_s"] = _seconds(where, "trigger for", v.strip(), allow_zero=False)
    return Trigger(**kw)


def make_spec(type_name: str, params: dict[str, Any], trigger: Trigger, where: str) -> FaultSpec:
    """Check the parameters against the fault type's fields and convert them."""
    cls = get(type_name)
    known = {p.name: p for p in cls.params()}
    out = []
    for key, raw in params.items():
        if key not in known:
            raise UsageError(f"{where}: fault {type_name} has no parameter {key!r} (known: "
                             f"{', '.join(known) or 'none'})")
        value = convert(f"{where}: {type_name}.{key}", raw, known[key].type)
        if isinstance(value, float) and not math.isfinite(value):
            raise UsageError(f"{where}: {type_name}.{key} must be finite, got {raw!r}")
        out.append((key, value))
    spec = FaultSpec(type_name, tuple(sorted(out)), trigger)
    try:
        spec.build().check()
    except ValueError as exc:
        raise UsageError(f"{where}: {type_name}.{exc}") from None
    return spec


def parse_spec(text: str, where: str = "--fault") -> FaultSpec:
    """Parse `TYPE[:k=v,...][@TRIGGER]`; any problem is a UsageError naming the key."""
    where = f"{where} {text!r}"
    head, at, trig = text.partition("@")
    type_name, colon, plist = head.strip().partition(":")
    if not type_name:
        raise UsageError(f"{where}: no fault type")
    params: dict[str, str] = {}
    if colon:
        for item in plist.split(","):
            if not item.strip():
                continue
            k, sep, v = item.partition("=")
            if not sep or not k.strip():
                raise UsageError(f"{where}: expected param=value, got {item!r}")
            params[k.strip()] = v.strip()
    get(type_name)  # unknown type first: that is the likelier mistake
    trigger = parse_trigger(trig, where) if at else Trigger(at_s=0.0)
    return make_spec(type_name, params, trigger, where)
