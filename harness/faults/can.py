"""CAN faults, applied through the bus's hook interface (`emulator.can.hooks`): bit errors
(error frames, retransmission, TEC/REC), drops, delays, a babbling node, bus-off of a node."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

from emulator.can.hooks import DROP, BitError, Delay, attach_babbler
from harness.faults import register
from harness.faults.base import (
    BoardName,
    Fault,
    FaultContext,
    Match,
    node_matches,
    param,
)

Sender = Literal["any", "PC", "ACC1", "ACC2", "ACC3", "SP"]


@dataclass(frozen=True)
class _Selective(Fault):
    """Common parameters: which frames are hit, and with what probability."""

    can_id: int = param(-1, "CAN id of the frames hit (-1: any id)")
    sender: Sender = param("any", "node whose frames are hit")
    probability: float = param(1.0, "chance that a matching frame is hit", "0..1")

    def check(self) -> None:
        if not 0.0 <= self.probability <= 1.0:
            raise ValueError("probability: must be within 0..1")
        if not -1 <= self.can_id <= 0x7FF:
            raise ValueError("can_id: -1 or an 11-bit id")

    def _hits(self, ctx: FaultContext) -> Callable[[str, int], bool]:
        rng, p, cid, snd = ctx.rng, self.probability, self.can_id, self.sender

        def hits(tx_name: str, can_id: int) -> bool:
            if (cid >= 0 and can_id != cid) or (snd != "any" and tx_name != snd):
                return False
            return p >= 1.0 or rng.random() < p

        return hits

    def detected_by(self) -> tuple[Match, ...]:
        return node_matches(self.sender) if self.sender != "any" else ()

    def _hooked(self, ctx: FaultContext, hook: object) -> Callable[[], None]:
        ctx.system.bus.add_hook(hook)
        return lambda: ctx.system.bus.remove_hook(hook)


@register
@dataclass(frozen=True)
class CanBitError(_Selective):
    """Transmissions of matching frames fail at a bit: an error frame follows, the sender's TEC
    rises by 8 and the controller retransmits (ISO 11898-1 fault confinement)."""

    name = "can.bit_error"
    summary = "matching transmissions fail at a bit (error frame, retransmission)"
    bit: int = param(20, "stuffed bit position of the error (SOF = 0)", "bit")

    def check(self) -> None:
        super().check()
        if not 1 <= self.bit <= 100:
            raise ValueError("bit: 1..100")

    def start(self, ctx: FaultContext) -> Callable[[], None]:
        hits, err = self._hits(ctx), BitError(self.bit, "tx", "bit")

        class Hook:
            def on_wire(self, tx, frame, t_ns, eof_bits):
                return err if hits(tx.name, frame.can_id) else None

        return self._hooked(ctx, Hook())


@register
@dataclass(frozen=True)
class CanDrop(_Selective):
    """Matching frames are lost between the application and the wire (the sender's driver
    believes they were sent)."""

    name = "can.drop"
    summary = "matching frames never reach the wire"

    def start(self, ctx: FaultContext) -> Callable[[], None]:
        hits = self._hits(ctx)

        class Hook:
            def on_queue(self, ctrl, frame, t_ns):
                return DROP if hits(ctrl.name, frame.can_id) else None

        return self._hooked(ctx, Hook())


@register
@dataclass(frozen=True)
class CanDelay(_Selective):
    """Matching frames enter their sender's TX queue late."""

    name = "can.delay"
    summary = "matching frames are queued late"
    delay_us: float = param(2000.0, "added queueing delay", "us")

    def check(self) -> None:
        super().check()
        if self.delay_us <= 0:
            raise ValueError("delay_us: must be > 0")

    def start(self, ctx: FaultContext) -> Callable[[], None]:
        hits, d = self._hits(ctx), Delay(round(self.delay_us * 1000))

        class Hook:
            def on_queue(self, ctrl, frame, t_ns):
                return d if hits(ctrl.name, frame.can_id) else None

        return self._hooked(ctx, Hook())


@register
@dataclass(frozen=True)
class CanBabble(Fault):
    """A node that always has a frame queued: with a low id it wins every arbitration and
    starves every other node."""

    name = "can.babble"
    summary = "a babbling node floods the bus with one id"
    can_id: int = param(0x001, "id the babbler sends (low = high priority)")
    dlc: int = param(8, "data bytes per frame", "bytes")

    def check(self) -> None:
        if not 0 <= self.can_id <= 0x7FF:
            raise ValueError("can_id: an 11-bit id")
        if not 0 <= self.dlc <= 8:
            raise ValueError("dlc: 0..8")

    def start(self, ctx: FaultContext) -> Callable[[], None]:
        bus = ctx.system.bus
        n = sum(c.name.startswith("BABBLER") for c in bus.controllers)
        attach_babbler(bus, f"BABBLER{n}", self.can_id, bytes(range(self.dlc)),
                       start_ns=ctx.now_ns, stop_ns=ctx.until_ns)
        return lambda: None  # the babbler stops by itself at until_ns

    def detected_by(self) -> tuple[Match, ...]:
        return (Match("heartbeat_lost"), Match("pc_watchdog"), Match("fault"))


@register
@dataclass(frozen=True)
class CanBusOff(Fault):
    """Every transmission attempt of one node fails (a broken transceiver): its TEC climbs by 8
    per attempt until the controller goes bus-off, recovers after 128 x 11 recessive bits, and
    goes bus-off again while the fault lasts."""

    name = "can.bus_off"
    summary = "a node's transmissions all fail until it is bus-off"
    node: BoardName = param("ACC2", "the node driven bus-off")

    def start(self, ctx: FaultContext) -> Callable[[], None]:
        err, name = BitError(20, "tx", "bit"), self.node

        class Hook:
            def on_wire(self, tx, frame, t_ns, eof_bits):
                return err if tx.name == name else None

        hook = Hook()
        ctx.system.bus.add_hook(hook)
        return lambda: ctx.system.bus.remove_hook(hook)

    def detected_by(self) -> tuple[Match, ...]:
        return (*node_matches(self.node), Match("fault", (("reason", "node_lost"),)))
