"""The CAN matrix: every frame the boards exchange, defined once.

The firmware packs and unpacks frames with the codecs built here; `harness.dbc` exports the
same definitions as a DBC file and `docs/can-matrix.md` is generated from them, so a trace
decoded with cantools shows exactly what the firmware meant.

Identifiers follow the CANopen predefined connection set (CiA 301): NMT 0x000, SYNC 0x080,
EMCY 0x080+node, TPDO1..4 0x180/0x280/0x380/0x480+node, RPDO1..4 0x200/0x300/0x400/0x500+node,
heartbeat 0x700+node.  All signals are little-endian (Intel) raw integers; `scale` turns the raw
value into the physical unit named by `unit` (fixed-point, independent of encoder resolution).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Final

# Node ids on the bus.  The PC is the NMT master and SYNC producer.
NODE_ACC1: Final = 1
NODE_ACC2: Final = 2
NODE_ACC3: Final = 3
NODE_SP: Final = 4
NODE_PC: Final = 5

NODE_NAMES: dict[int, str] = {
    NODE_ACC1: "ACC1",
    NODE_ACC2: "ACC2",
    NODE_ACC3: "ACC3",
    NODE_SP: "SP",
    NODE_PC: "PC",
}

# Function codes (CiA 301 predefined connection set).
NMT_ID: Final = 0x000
SYNC_ID: Final = 0x080
EMCY_BASE: Final = 0x080
TPDO_BASE: Final = (0x180, 0x280, 0x380, 0x480)
RPDO_BASE: Final = (0x200, 0x300, 0x400, 0x500)
HEARTBEAT_BASE: Final = 0x700

# NMT commands and node states (CiA 301).
NMT_START: Final = 0x01
NMT_STOP: Final = 0x02
NMT_PREOP: Final = 0x80
NMT_RESET_NODE: Final = 0x81
NMT_RESET_COMM: Final = 0x82
STATE_BOOTUP: Final = 0x00
STATE_STOPPED: Final = 0x04
STATE_OPERATIONAL: Final = 0x05
STATE_PREOPERATIONAL: Final = 0x7F

HEARTBEAT_STATES = {
    STATE_BOOTUP: "BootUp",
    STATE_STOPPED: "Stopped",
    STATE_OPERATIONAL: "Operational",
    STATE_PREOPERATIONAL: "PreOperational",
}
NMT_COMMANDS = {
    NMT_START: "Start",
    NMT_STOP: "Stop",
    NMT_PREOP: "EnterPreOperational",
    NMT_RESET_NODE: "ResetNode",
    NMT_RESET_COMM: "ResetCommunication",
}

# Fixed-point units of positions on the bus.
ROT_SCALE: Final = 1e-6  # rad per raw unit (micro-radian)
LIN_SCALE: Final = 1e-7  # m per raw unit (0.1 micrometre)
RPM_SCALE: Final = 1.0  # rpm per raw unit

# Axis layout: ACC n drives two channels.  (name, kind) with kind "rot", "lin" or "rpm".
ACC_CHANNELS: dict[int, tuple[tuple[str, str], tuple[str, str]]] = {
    NODE_ACC1: (("theta1", "rot"), ("theta2", "rot")),
    NODE_ACC2: (("z", "lin"), ("roll", "rot")),
    NODE_ACC3: (("pitch", "rot"), ("spindle", "rpm")),
}
AXES = ("theta1", "theta2", "z", "roll", "pitch")
AXIS_KIND = {"theta1": "rot", "theta2": "rot", "z": "lin", "roll": "rot", "pitch": "rot",
             "spindle": "rpm"}
KIND_SCALE = {"rot": ROT_SCALE, "lin": LIN_SCALE, "rpm": RPM_SCALE}
KIND_UNIT = {"rot": "rad", "lin": "m", "rpm": "rpm"}


@dataclass(frozen=True)
class Signal:
    """One signal: `length` bits from `start` (Intel bit numbering, little-endian)."""

    name: str
    start: int
    length: int
    signed: bool = False
    scale: float = 1.0
    offset: float = 0.0
    unit: str = ""
    comment: str = ""
    choices: tuple[tuple[int, str], ...] = ()

    @property
    def minimum(self) -> float:
        raw = -(1 << (self.length - 1)) if self.signed else 0
        return raw * self.scale + self.offset

    @property
    def maximum(self) -> float:
        raw = (1 << (self.length - 1)) - 1 if self.signed else (1 << self.length) - 1
        return raw * self.scale + self.offset


@dataclass(frozen=True)
class MessageDef:
    """One frame of the matrix."""

    name: str
    frame_id: int
    length: int
    sender: str
    receivers: tuple[str, ...]
    signals: tuple[Signal, ...]
    cycle_time_ms: int | None = None
    comment: str = ""
    codec: Codec = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "codec", Codec(self))


class Codec:
    """Packs raw integer signal values into frame bytes and back, in signal order.

    Built once per message; the hot path is integer shifts and `int.to_bytes`, no lookups.
    """

    __slots__ = ("_fields", "_length", "names")

    def __init__(self, msg: MessageDef) -> None:
        self._length = msg.length
        self.names = tuple(s.name for s in msg.signals)
        self._fields = tuple(
            (s.start, (1 << s.length) - 1, (1 << (s.length - 1)) if s.signed else 0)
            for s in msg.signals
        )
        for s in msg.signals:
            if s.start + s.length > 8 * msg.length:
                raise ValueError(f"{msg.name}.{s.name} does not fit in {msg.length} bytes")

    def pack(self, *raw: int) -> bytes:
        """Raw integers (one per signal, in order) -> frame data.  Out-of-range values wrap."""
        word = 0
        for (start, mask, _), value in zip(self._fields, raw, strict=True):
            word |= (int(value) & mask) << start
        return word.to_bytes(self._length, "little")

    def unpack(self, data: bytes) -> tuple[int, ...]:
        """Frame data -> raw integers, sign-extended where the signal is signed."""
        word = int.from_bytes(data, "little")
        out = []
        for start, mask, sign in self._fields:
            v = (word >> start) & mask
            if sign and v & sign:
                v -= mask + 1
            out.append(v)
        return tuple(out)


def _hb(node: int) -> MessageDef:
    name = NODE_NAMES[node]
    return MessageDef(
        f"{name}_HEARTBEAT", HEARTBEAT_BASE + node, 1, name, ("PC",) if node != NODE_PC else (),
        (Signal("state", 0, 7, choices=tuple(HEARTBEAT_STATES.items()),
                comment="NMT state of the producer"),
         Signal("reserved", 7, 1, comment="CiA 301: reserved, always 0")),
        cycle_time_ms=100, comment="CANopen heartbeat / boot-up (state 0)")


def _emcy(node: int) -> MessageDef:
    name = NODE_NAMES[node]
    return MessageDef(
        f"{name}_EMCY", EMCY_BASE + node, 8, name, ("PC", "SP") if node != NODE_SP else ("PC",),
        (Signal("error_code", 0, 16, comment="CiA 301 emergency error code"),
         Signal("error_register", 16, 8),
         Signal("axis", 24, 8, comment="channel on the board, 0xFF for the board"),
         Signal("detail", 32, 32, signed=True, comment="manufacturer-specific value")),
        comment="Emergency object, sent once when a fault is raised")


def _pos_signal(axis: str, start: int, suffix: str, comment: str) -> Signal:
    kind = AXIS_KIND[axis]
    return Signal(f"{axis}_{suffix}", start, 32, signed=True, scale=KIND_SCALE[kind],
                  unit=KIND_UNIT[kind], comment=comment)


_POS_COMMENT = {"rot": "primary (motor) encoder, latched at SYNC",
                "lin": "primary (motor) encoder, latched at SYNC",
                "rpm": "commanded spindle speed at SYNC (no tachometer is wired)"}


def _acc_msgs(node: int) -> list[MessageDef]:
    name = NODE_NAMES[node]
    (a0, k0), (a1, k1) = ACC_CHANNELS[node]
    ferr_scale = {"rot": 1e-6, "lin": 1e-7, "rpm": 1.0}
    return [
        MessageDef(
            f"{name}_SETPOINT", RPDO_BASE[0] + node, 8, "PC", (name,),
            (_pos_signal(a0, 0, "cmd", "set-point for the tick after the next SYNC"),
             _pos_signal(a1, 32, "cmd", "set-point for the tick after the next SYNC")),
            cycle_time_ms=18, comment="RPDO1: set-points, sent every real-time tick"),
        MessageDef(
            f"{name}_CONTROL", RPDO_BASE[1] + node, 2, "PC", (name,),
            (Signal(f"{a0}_enable", 0, 1), Signal(f"{a1}_enable", 1, 1),
             Signal("fault_reset", 2, 1, comment="rising edge clears latched faults"),
             Signal("sequence", 8, 8, comment="incremented by the PC on every change")),
            comment="RPDO2: amplifier enables, sent on change"),
        MessageDef(
            f"{name}_POSITION", TPDO_BASE[0] + node, 8, name, ("PC", "SP"),
            (_pos_signal(a0, 0, "pos", _POS_COMMENT[k0]),
             _pos_signal(a1, 32, "pos", _POS_COMMENT[k1])),
            cycle_time_ms=18, comment="TPDO1: synchronous, positions latched at SYNC"),
        MessageDef(
            f"{name}_STATUS", TPDO_BASE[1] + node, 8, name, ("PC",),
            (Signal(f"{a0}_enabled", 0, 1), Signal(f"{a0}_following_error", 1, 1),
             Signal(f"{a0}_limit", 2, 1), Signal(f"{a0}_amp_fault", 3, 1),
             Signal(f"{a1}_enabled", 8, 1), Signal(f"{a1}_following_error", 9, 1),
             Signal(f"{a1}_limit", 10, 1), Signal(f"{a1}_amp_fault", 11, 1),
             Signal("power_ok", 16, 1, comment="amplifier power rail sensed"),
             Signal(f"{a0}_ferr", 24, 16, signed=True, scale=ferr_scale[k0],
                    unit=KIND_UNIT[k0], comment="following error at SYNC"),
             Signal(f"{a1}_ferr", 40, 16, signed=True, scale=ferr_scale[k1],
                    unit=KIND_UNIT[k1], comment="following error at SYNC")),
            cycle_time_ms=18, comment="TPDO2: synchronous, axis status at SYNC"),
    ]


def _sp_msgs() -> list[MessageDef]:
    return [
        MessageDef(
            "SP_ENC_A", TPDO_BASE[0] + NODE_SP, 8, "SP", ("PC",),
            (_pos_signal("theta1", 0, "red", "redundant (output shaft) encoder at SYNC"),
             _pos_signal("theta2", 32, "red", "redundant (output shaft) encoder at SYNC")),
            cycle_time_ms=18, comment="TPDO1: redundant encoders, latched at SYNC"),
        MessageDef(
            "SP_ENC_B", TPDO_BASE[1] + NODE_SP, 8, "SP", ("PC",),
            (_pos_signal("z", 0, "red", "redundant (output shaft) encoder at SYNC"),
             _pos_signal("roll", 32, "red", "redundant (output shaft) encoder at SYNC")),
            cycle_time_ms=18, comment="TPDO2: redundant encoders, latched at SYNC"),
        MessageDef(
            "SP_STATUS", TPDO_BASE[2] + NODE_SP, 8, "SP", ("PC",),
            (_pos_signal("pitch", 0, "red", "redundant (output shaft) encoder at SYNC"),
             Signal("pause", 32, 1, comment="force pause threshold exceeded"),
             Signal("stop", 33, 1, comment="force stop threshold tripped the relay"),
             Signal("relay_permit", 34, 1, comment="SP drives the relay permit line"),
             Signal("power_sensed", 35, 1, comment="motor power rail is live"),
             Signal("encoder_mismatch", 36, 1, comment="redundant vs primary cross-check"),
             Signal("pause_check_enabled", 37, 1),
             Signal("force_mag", 40, 16, scale=0.01, unit="N",
                    comment="magnitude of the sensed force at SYNC"),
             Signal("sequence", 56, 8, comment="force block sequence counter (low byte)")),
            cycle_time_ms=18, comment="TPDO3: pitch redundant encoder and safety status"),
    ]


def _pc_msgs() -> list[MessageDef]:
    return [
        MessageDef(
            "NMT", NMT_ID, 2, "PC", ("ACC1", "ACC2", "ACC3", "SP"),
            (Signal("command", 0, 8, choices=tuple(NMT_COMMANDS.items())),
             Signal("node_id", 8, 8, comment="0 addresses every node")),
            comment="NMT node control from the master"),
        MessageDef(
            "SYNC", SYNC_ID, 1, "PC", ("ACC1", "ACC2", "ACC3", "SP"),
            (Signal("counter", 0, 8, comment="1..240, wraps"),),
            cycle_time_ms=18, comment="SYNC from the PC at each real-time tick"),
    ]


def _build() -> tuple[MessageDef, ...]:
    msgs: list[MessageDef] = _pc_msgs()
    for node in (NODE_ACC1, NODE_ACC2, NODE_ACC3):
        msgs += _acc_msgs(node)
    msgs += _sp_msgs()
    for node in sorted(NODE_NAMES):
        msgs.append(_emcy(node))
        msgs.append(_hb(node))
    msgs.sort(key=lambda m: m.frame_id)
    ids = [m.frame_id for m in msgs]
    if len(set(ids)) != len(ids):
        raise AssertionError("duplicate CAN id in the matrix")
    return tuple(msgs)


MESSAGES: tuple[MessageDef, ...] = _build()
BY_ID: dict[int, MessageDef] = {m.frame_id: m for m in MESSAGES}
BY_NAME: dict[str, MessageDef] = {m.name: m for m in MESSAGES}


def message(name: str) -> MessageDef:
    """The message called `name` (KeyError naming it if there is none)."""
    return BY_NAME[name]
