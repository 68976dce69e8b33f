"""What a fault is: a frozen dataclass of typed parameters that knows how to act on the hardware.

A fault type is a subclass of `Fault` declared as a frozen dataclass; each field is one
parameter, with its type (the annotation), its default, its unit and a line of documentation
(`param(...)`).  `start(ctx)` applies the fault through a hardware hook point (a bus hook, an
encoder or DAC register filter, the A/D input, the DPM, the relay, a board's timer or
oscillator, a plant event) and returns the function that takes it away again; it never touches
a firmware variable.  `detected_by()` says which safety events name it (for the detection
latency).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import MISSING, dataclass, field, fields
from typing import Any, ClassVar, Literal, get_type_hints

import numpy as np

from emulator.system import ACC_NODES, AXIS_INDEX
from firmware import canmatrix as cm

Axis = Literal["theta1", "theta2", "z", "roll", "pitch"]
DacAxis = Literal["theta1", "theta2", "z", "roll", "pitch", "spindle"]
BoardName = Literal["PC", "ACC1", "ACC2", "ACC3", "SP"]
Encoder = Literal["primary", "redundant"]

NODE_OF_BOARD = {name: node for node, name in cm.NODE_NAMES.items()}


def param(default: Any, doc: str, unit: str = "") -> Any:
    """A fault parameter: its default, one line of documentation and its unit."""
    return field(default=default, metadata={"doc": doc, "unit": unit})


@dataclass(frozen=True)
class ParamInfo:
    """One parameter of a fault type, as `robodoc-emu faults` and docs/faults.md list it."""

    name: str
    type: Any
    default: Any
    unit: str
    doc: str

    @property
    def type_name(self) -> str:
        tp = self.type
        if getattr(tp, "__origin__", None) is Literal:
            return "|".join(str(a) for a in tp.__args__)
        return getattr(tp, "__name__", str(tp)).replace("typing.", "")


@dataclass(frozen=True)
class Match:
    """A safety event that names a fault: its kind and the details it must carry."""

    kind: str
    details: tuple[tuple[str, Any], ...] = ()

    def matches(self, kind: str, details: dict[str, Any]) -> bool:
        return kind == self.kind and all(details.get(k) == v for k, v in self.details)


# Events by which the firmware or the hardware models react to something wrong.  A fault that
# names no more specific events is detected by the first of these after it acted.
SAFETY_EVENTS = ("emcy", "fault", "heartbeat_lost", "encoder_mismatch", "acc_fault",
                 "force_pause", "force_stop", "pause", "sp_stop", "power_lost", "pc_watchdog",
                 "relay_not_open", "torn_read", "force_stale", "rt_overrun", "can_tx_dropped")


@dataclass
class FaultContext:
    """What a fault may reach while it acts: the hardware of the system, its own random stream,
    and the instant its activity ends (None: permanent)."""

    system: Any
    rng: np.random.Generator
    until_ns: int | None

    @property
    def now_ns(self) -> int:
        return self.system.env.now


@dataclass(frozen=True)
class Fault:
    """Base of every fault type (subclasses are frozen dataclasses of their parameters)."""

    name: ClassVar[str] = ""
    summary: ClassVar[str] = ""

    def start(self, ctx: FaultContext) -> Callable[[], None]:
        """Apply the fault now; return the function that removes it."""
        raise NotImplementedError

    def check(self) -> None:
        """Range checks of the parameters: ValueError("param: reason")."""

    def detected_by(self) -> tuple[Match, ...]:
        """Safety events that name this fault (empty: any of `SAFETY_EVENTS`)."""
        return ()

    @classmethod
    def params(cls) -> tuple[ParamInfo, ...]:
        hints = get_type_hints(cls)
        out = []
        for f in fields(cls):
            default = None if f.default is MISSING else f.default
            out.append(ParamInfo(f.name, hints[f.name], default, f.metadata.get("unit", ""),
                                 f.metadata.get("doc", "")))
        return tuple(out)


# -- where an axis, a board or a node lives ---------------------------------------------------
def acc_channel(system: Any, axis: str) -> tuple[Any, int]:
    """The ACC board and channel (0/1) that drives `axis`."""
    node, ch = axis_node_channel(axis)
    return system.accs[ACC_NODES.index(node)], ch


def axis_node_channel(axis: str) -> tuple[int, int]:
    """CAN node id of the ACC that drives `axis`, and its channel there."""
    for node in ACC_NODES:
        for ch, (name, _kind) in enumerate(cm.ACC_CHANNELS[node]):
            if name == axis:
                return node, ch
    raise KeyError(axis)


def board(system: Any, name: str) -> Any:
    return next(b for b in (system.pc, *system.accs, system.sp) if b.name == name)


def axis_index(axis: str) -> int:
    return AXIS_INDEX[axis]


def node_matches(name: str) -> tuple[Match, ...]:
    """The events by which the network notices a node gone: its heartbeat, the PC's fault."""
    node = NODE_OF_BOARD[name]
    return (Match("heartbeat_lost", (("node", node),)), Match("emcy", (("node", node),)))


def add_filter(filters: list, fn: Callable) -> Callable[[], None]:
    """Append a register filter; the returned function removes exactly that one."""
    filters.append(fn)

    def remove() -> None:
        if fn in filters:
            filters.remove(fn)

    return remove
