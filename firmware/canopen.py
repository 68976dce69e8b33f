"""CANopen network management (CiA 301 subset) shared by every board's firmware.

`NmtSlave` is the NMT state machine plus heartbeat producer that each node runs: on reset it
sends its boot-up message (heartbeat with state 0) and enters pre-operational; NMT Start makes
it operational, and only then may the firmware exchange PDOs.  `NmtMaster` is what the PC adds
on top: it collects boot-ups, starts the network, and consumes heartbeats to report nodes that
fall silent or reboot.

Each slave also carries the node's SDO server (`firmware.sdo`) on its object dictionary
(`firmware.objdict`) and its EMCY producer (`Emcy`), which keeps the error register 0x1001 and
the error history 0x1003.  NMT Reset Node / Reset Communication take a boot time: the node is
silent (initialising) for `reset_node_ns` / `reset_comm_ns`, then sends its boot-up.

Everything is driven from the owning board's handlers (`tick()` from its timer interrupt,
`handle_frame()` from its frame interrupt) and reads time only through `hal.now_ns()`, so the
objects do bounded work and need no scheduler of their own.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable, Iterable
from typing import Any

from firmware import canmatrix as cm
from firmware import objdict as od
from firmware.sdo import ABORT_VALUE, SdoServer

_HB_CODEC = cm.message("PC_HEARTBEAT").codec  # all heartbeats share one layout
_NMT_CODEC = cm.message("NMT").codec

DEFAULT_HEARTBEAT_PERIOD_NS = 100_000_000  # CiA 301 producer time, 100 ms
# Boot times after an NMT reset command: a Reset Node restarts the application (firmware
# initialisation), a Reset Communication only the CAN layer.
DEFAULT_RESET_NODE_NS = 50_000_000
DEFAULT_RESET_COMM_NS = 2_000_000
_EMCY_CODEC = cm.message("PC_EMCY").codec  # all EMCY objects share one layout
ERR_GENERIC = 0x01  # error register bit 0: set while any error is active


def heartbeat_frame(state: int) -> bytes:
    """Heartbeat / boot-up payload for NMT `state` (bit 7 reserved, 0)."""
    return _HB_CODEC.pack(state, 0)


def nmt_frame(command: int, node_id: int = 0) -> bytes:
    """NMT node-control payload; node_id 0 addresses every node."""
    return _NMT_CODEC.pack(command, node_id)


class Emcy:
    """EMCY producer of one node, with the error register (0x1001) and history (0x1003).

    `raise_error` sends the EMCY of a new condition once while it is active, `clear` sends
    EMCY 0x0000 (error reset) when conditions clear, with the register that remains (CiA 301:
    also when other conditions stay active; register 0 once the last one has cleared).  A
    condition is identified by its ``key``, by default its (code, axis): a node that can have
    two conditions with the same code and axis at once (the SP: two silent ACCs) gives each
    its own key.  Frames are sent only where CiA 301 allows EMCY (pre-operational,
    operational); the register and the history follow in every state.
    """

    def __init__(self, node_id: int, hal: Any, sdo: SdoServer,
                 allowed: Callable[[], bool]) -> None:
        self.can_id = cm.EMCY_BASE + node_id
        self.hal = hal
        self.sdo = sdo
        self.allowed = allowed
        # key -> (code, axis, register bits) of each active condition
        self.active: dict[Hashable, tuple[int, int, int]] = {}

    @property
    def register(self) -> int:
        """0x1001: the OR of the active conditions' bits, bit 0 (generic) while any is."""
        reg = 0
        for _code, _axis, bits in self.active.values():
            reg |= bits
        return reg | ERR_GENERIC if self.active else 0

    def raise_error(self, code: int, register_bits: int, axis: int = 0xFF,
                    detail: int = 0, key: Hashable = None) -> bool:
        """A condition appeared; True if its EMCY was sent."""
        if key is None:
            key = (code, axis)
        if key in self.active:
            return False
        self.active[key] = (code, axis, register_bits)
        values = self.sdo.values
        history = [values[(0x1003, i)] for i in range(1, od.ERROR_FIELD_SIZE)]
        for i, v in enumerate([code, *history], start=1):  # newest first
            values[(0x1003, i)] = v
        values[(0x1003, 0)] = min(od.ERROR_FIELD_SIZE, int(values[(0x1003, 0)]) + 1)
        values[(0x1001, 0)] = self.register
        return self._send(code, axis, detail)

    def clear(self, code: int | None = None, axis: int | None = None,
              key: Hashable = None) -> bool:
        """Conditions cleared: one ``key``, else all those matching ``code`` and ``axis``
        (None matches any; no argument: all).  True if EMCY 0x0000 was sent."""
        if key is not None:
            gone = [key] if key in self.active else []
        else:
            gone = [k for k, (c, a, _bits) in self.active.items()
                    if (code is None or c == code) and (axis is None or a == axis)]
        if not gone:
            return False
        for k in gone:
            del self.active[k]
        self.sdo.values[(0x1001, 0)] = self.register
        return self._send(0x0000, 0xFF, 0)

    def _send(self, code: int, axis: int, detail: int) -> bool:
        if not self.allowed():
            return False
        detail = max(-(1 << 31), min((1 << 31) - 1, detail))
        self.hal.can_send(self.can_id, _EMCY_CODEC.pack(code, self.register, axis, detail))
        return True


class NmtSlave:
    """NMT slave state machine, heartbeat producer, SDO server and EMCY producer of one node.

    `on_reset_node` is called when an NMT Reset Node command arrives (the firmware re-runs its
    own reset, which calls `reset()`); Reset Communication only restarts the CAN layer.  Both
    leave the node initialising (state 0: silent, deaf to everything) for its boot time; the
    boot-up follows from `tick()`.  ``dictionary`` is the node's object dictionary (the
    standard objects of `objdict.node_dictionary` if None).
    """

    def __init__(self, node_id: int, hal: Any,
                 heartbeat_period_ns: int = DEFAULT_HEARTBEAT_PERIOD_NS,
                 on_reset_node: Callable[[], None] | None = None,
                 dictionary: od.NodeDictionary | None = None,
                 reset_node_ns: int = DEFAULT_RESET_NODE_NS,
                 reset_comm_ns: int = DEFAULT_RESET_COMM_NS) -> None:
        self.node_id = node_id
        self.hal = hal
        self.heartbeat_period_ns = heartbeat_period_ns
        self._hb_default_ns = heartbeat_period_ns
        self.on_reset_node = on_reset_node
        self.reset_node_ns = reset_node_ns
        self.reset_comm_ns = reset_comm_ns
        if dictionary is None:
            dictionary = od.node_dictionary(node_id, heartbeat_ms=heartbeat_period_ns
                                            // 1_000_000)
        self.sdo = SdoServer(dictionary, self._on_sdo_write)
        self.emcy = Emcy(node_id, hal, self.sdo, lambda: self.emcy_allowed)
        self.state = cm.STATE_BOOTUP
        # Time of the next heartbeat (or of the boot-up while initialising); callers on a hot
        # path may skip `tick()` before it.
        self.next_heartbeat_ns = 0
        self._boot_delay_ns = 0
        self._booting = False

    @property
    def operational(self) -> bool:
        """PDOs may be sent and are accepted only in this state."""
        return self.state == cm.STATE_OPERATIONAL

    @property
    def emcy_allowed(self) -> bool:
        """EMCY is allowed in pre-operational and operational (not in stopped)."""
        return self.state in (cm.STATE_OPERATIONAL, cm.STATE_PREOPERATIONAL)

    def reset(self) -> None:
        """Initialisation finished: boot-up and pre-operational, at once at power-on or after
        the boot time of an NMT reset command."""
        self.state = cm.STATE_BOOTUP
        self.emcy.active.clear()
        if self._boot_delay_ns:
            self._booting = True
            self.next_heartbeat_ns = self.hal.now_ns() + self._boot_delay_ns
            self._boot_delay_ns = 0
            return
        self._boot_up()

    def _boot_up(self) -> None:
        self._booting = False
        self.hal.can_send(cm.HEARTBEAT_BASE + self.node_id, heartbeat_frame(cm.STATE_BOOTUP))
        self.state = cm.STATE_PREOPERATIONAL
        self.next_heartbeat_ns = self.hal.now_ns() + self.heartbeat_period_ns

    def enter(self, state: int) -> None:
        """Local state change (the NMT master uses it to put itself operational)."""
        self.state = state

    def tick(self, now: int | None = None) -> None:
        """Heartbeat producer (and end of a reset's boot time); call from the board's periodic
        interrupt.  `now` is the handler's `hal.now_ns()` if it already read it."""
        if now is None:
            now = self.hal.now_ns()
        if self._booting:
            if now >= self.next_heartbeat_ns:
                self._boot_up()
            return
        if self.heartbeat_period_ns <= 0:
            self.next_heartbeat_ns = now + self._hb_default_ns  # nothing due: stay off the path
            return
        if now >= self.next_heartbeat_ns:
            self.hal.can_send(cm.HEARTBEAT_BASE + self.node_id, heartbeat_frame(self.state))
            # Keep the nominal grid (no drift from tick granularity) unless far behind.
            self.next_heartbeat_ns += self.heartbeat_period_ns
            if self.next_heartbeat_ns <= now:
                self.next_heartbeat_ns = now + self.heartbeat_period_ns

    def pdo(self, can_id: int, data: bytes) -> bool:
        """Send a PDO (only while operational) and keep its image for SDO reads."""
        if self.state != cm.STATE_OPERATIONAL:
            return False
        self.sdo.pdo_image(can_id, data)
        return self.hal.can_send(can_id, data)

    @property
    def rx_ids(self) -> frozenset[int]:
        """The identifiers `handle_frame` consumes: NMT commands and this node's SDO requests."""
        return frozenset((cm.NMT_ID, self.sdo.rx_id))

    def handle_frame(self, can_id: int, data: bytes) -> bool:
        """Consume an NMT frame addressed to this node (or all) or an SDO request to it;
        True if it was one."""
        if can_id == self.sdo.rx_id:
            if self.emcy_allowed:  # SDO works in pre-operational and operational only
                resp = self.sdo.handle(bytes(data))
                if resp is not None:
                    self.hal.can_send(self.sdo.tx_id, resp)
            return True
        if can_id != cm.NMT_ID or len(data) < 2:
            return False
        command, node = _NMT_CODEC.unpack(bytes(data[:2]))
        if node not in (0, self.node_id) or self._booting:
            return True
        if command == cm.NMT_START:
            self.state = cm.STATE_OPERATIONAL
        elif command == cm.NMT_STOP:
            self.state = cm.STATE_STOPPED
        elif command == cm.NMT_PREOP:
            self.state = cm.STATE_PREOPERATIONAL
        elif command == cm.NMT_RESET_NODE:
            self._boot_delay_ns = self.reset_node_ns
            self.sdo.reset(0x0000, 0xFFFF)
            self.heartbeat_period_ns = self._hb_default_ns
            if self.on_reset_node is not None:
                self.on_reset_node()  # the firmware's reset calls self.reset()
            else:
                self.reset()
        elif command == cm.NMT_RESET_COMM:
            self._boot_delay_ns = self.reset_comm_ns
            self.sdo.reset(0x1000, 0x1FFF)  # the communication profile area
            self.heartbeat_period_ns = self._hb_default_ns
            self.reset()
        return True

    def _on_sdo_write(self, index: int, sub: int, value: int | str) -> int | None:
        if index == 0x1017:
            self.heartbeat_period_ns = int(value) * 1_000_000
            self.next_heartbeat_ns = self.hal.now_ns()  # the new period starts now
        elif index == 0x1003 and sub == 0:
            if value != 0:
                return ABORT_VALUE  # CiA 301: only 0 (clear the history) may be written
            for i in range(1, od.ERROR_FIELD_SIZE + 1):
                self.sdo.values[(0x1003, i)] = 0
        return None


class NmtMaster:
    """NMT master and heartbeat consumer (the PC).

    Starts all nodes with one broadcast NMT Start once every expected node has sent its boot-up
    or `boot_timeout_ns` after `reset()`, whichever comes first.  A node that boots late (its
    first boot-up after the start) is started individually at once.  A node whose heartbeat is
    missing for longer than `consumer_timeout_ns` is reported once as `heartbeat_lost` (and
    `heartbeat_restored` when it comes back); `lost` holds the currently missing nodes.

    Another master may share the bus.  A started node that reboots (boot-up again, e.g. an
    outside tool's Reset Node) or that leaves operational without the PC having asked (an
    outside Stop or Enter Pre-operational, seen in its heartbeat) is reported once
    (`node_reboot` / `node_state`) and held in `unexpected` (node -> state); the PC does not
    command it back itself: its supervisor decides when (`restart`, reported as
    `nmt_restart`).
    """

    def __init__(self, hal: Any, nodes: Iterable[int], boot_timeout_ns: int = 2_000_000_000,
                 consumer_timeout_ns: int = 250_000_000) -> None:
        self.hal = hal
        self.nodes = tuple(nodes)
        self.boot_timeout_ns = boot_timeout_ns
        self.consumer_timeout_ns = consumer_timeout_ns
        self.started = False
        self.booted: set[int] = set()
        self.lost: set[int] = set()
        self.node_state: dict[int, int] = {}
        self.unexpected: dict[int, int] = {}
        self._operational: set[int] = set()  # seen operational since the start
        self._last_seen_ns: dict[int, int] = {}
        self._reset_ns = 0

    def reset(self) -> None:
        self.started = False
        self.unexpected.clear()
        self._operational.clear()
        self.booted.clear()
        self.lost.clear()
        self.node_state.clear()
        self._last_seen_ns.clear()
        self._reset_ns = self.hal.now_ns()

    def handle_frame(self, can_id: int, data: bytes) -> bool:
        """Consume a heartbeat / boot-up of an expected node; True if it was one."""
        node = can_id - cm.HEARTBEAT_BASE
        if node not in self.nodes or not data:
            return False
        state = data[0] & 0x7F
        now = self.hal.now_ns()
        self._last_seen_ns[node] = now
        self.node_state[node] = state
        if node in self.lost:
            self.lost.discard(node)
            self.hal.report("heartbeat_restored", node=node, name=cm.NODE_NAMES.get(node))
        if not self.started:
            if state == cm.STATE_BOOTUP:
                self.booted.add(node)
            return True
        if state == cm.STATE_BOOTUP:
            if node not in self.booted:
                # Booted late: it waits in pre-operational until told to start.
                self.booted.add(node)
                self.hal.report("node_late", node=node, name=cm.NODE_NAMES.get(node))
                self.hal.can_send(cm.NMT_ID, nmt_frame(cm.NMT_START, node))
            elif self.unexpected.get(node) != state:
                self.unexpected[node] = state
                self._operational.discard(node)
                self.hal.report("node_reboot", node=node, name=cm.NODE_NAMES.get(node))
        elif state == cm.STATE_OPERATIONAL:
            self._operational.add(node)
            if node in self.unexpected:
                del self.unexpected[node]  # someone (another master) started it again
                self.hal.report("node_state", node=node, name=cm.NODE_NAMES.get(node),
                                state="Operational")
        elif node in self._operational and self.unexpected.get(node) not in (
                state, cm.STATE_BOOTUP):
            # Left operational after having been there (a heartbeat queued before the Start
            # arrived may still say pre-operational: that is no transition).
            self.unexpected[node] = state
            self.hal.report("node_state", node=node, name=cm.NODE_NAMES.get(node),
                            state=cm.HEARTBEAT_STATES.get(state, hex(state)))
        return True

    def restart(self, node: int, reason: str) -> None:
        """Command a node back to operational (the supervisor's decision, reported)."""
        self.unexpected.pop(node, None)
        self.hal.can_send(cm.NMT_ID, nmt_frame(cm.NMT_START, node))
        self.hal.report("nmt_restart", node=node, name=cm.NODE_NAMES.get(node), reason=reason)

    def tick(self) -> bool:
        """Call every RT tick.  True on the tick the network was started."""
        now = self.hal.now_ns()
        if not self.started:
            all_in = all(n in self.booted for n in self.nodes)
            if all_in or now - self._reset_ns >= self.boot_timeout_ns:
                self.hal.can_send(cm.NMT_ID, nmt_frame(cm.NMT_START, 0))
                self.started = True
                missing = [n for n in self.nodes if n not in self.booted]
                self.hal.report("nmt_start", booted=sorted(self.booted), missing=missing)
                # Consumer timing starts now for everyone, so a silent node is seen as lost.
                for n in self.nodes:
                    self._last_seen_ns.setdefault(n, now)
                return True
            return False
        for n in self.nodes:
            if n not in self.lost and now - self._last_seen_ns.get(n, now) > \
                    self.consumer_timeout_ns:
                self.lost.add(n)
                self.hal.report("heartbeat_lost", node=n, name=cm.NODE_NAMES.get(n))
        return False
