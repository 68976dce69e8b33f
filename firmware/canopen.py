"""CANopen network management (CiA 301 subset) shared by every board's firmware.

`NmtSlave` is the NMT state machine plus heartbeat producer that each node runs: on reset it
sends its boot-up message (heartbeat with state 0) and enters pre-operational; NMT Start makes
it operational, and only then may the firmware exchange PDOs.  `NmtMaster` is what the PC adds
on top: it collects boot-ups, starts the network, and consumes heartbeats to report nodes that
fall silent or reboot.

Everything is driven from the owning board's handlers (`tick()` from its timer interrupt,
`handle_frame()` from its frame interrupt) and reads time only through `hal.now_ns()`, so the
objects do bounded work and need no scheduler of their own.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any

from firmware import canmatrix as cm

_HB_CODEC = cm.message("PC_HEARTBEAT").codec  # all heartbeats share one layout
_NMT_CODEC = cm.message("NMT").codec

DEFAULT_HEARTBEAT_PERIOD_NS = 100_000_000  # CiA 301 producer time, 100 ms


def heartbeat_frame(state: int) -> bytes:
    """Heartbeat / boot-up payload for NMT `state` (bit 7 reserved, 0)."""
    return _HB_CODEC.pack(state, 0)


def nmt_frame(command: int, node_id: int = 0) -> bytes:
    """NMT node-control payload; node_id 0 addresses every node."""
    return _NMT_CODEC.pack(command, node_id)


class NmtSlave:
    """NMT slave state machine and heartbeat producer of one node.

    `on_reset_node` is called when an NMT Reset Node command arrives (the firmware re-runs its
    own reset); Reset Communication only restarts the NMT layer (new boot-up message).
    """

    def __init__(self, node_id: int, hal: Any,
                 heartbeat_period_ns: int = DEFAULT_HEARTBEAT_PERIOD_NS,
                 on_reset_node: Callable[[], None] | None = None) -> None:
        self.node_id = node_id
        self.hal = hal
        self.heartbeat_period_ns = heartbeat_period_ns
        self.on_reset_node = on_reset_node
        self.state = cm.STATE_BOOTUP
        # Time of the next heartbeat; callers on a hot path may skip `tick()` before it.
        self.next_heartbeat_ns = 0

    @property
    def operational(self) -> bool:
        """PDOs may be sent and are accepted only in this state."""
        return self.state == cm.STATE_OPERATIONAL

    @property
    def emcy_allowed(self) -> bool:
        """EMCY is allowed in pre-operational and operational (not in stopped)."""
        return self.state in (cm.STATE_OPERATIONAL, cm.STATE_PREOPERATIONAL)

    def reset(self) -> None:
        """Initialisation finished: send boot-up, enter pre-operational autonomously."""
        self.state = cm.STATE_BOOTUP
        self.hal.can_send(cm.HEARTBEAT_BASE + self.node_id, heartbeat_frame(cm.STATE_BOOTUP))
        self.state = cm.STATE_PREOPERATIONAL
        self.next_heartbeat_ns = self.hal.now_ns() + self.heartbeat_period_ns

    def enter(self, state: int) -> None:
        """Local state change (the NMT master uses it to put itself operational)."""
        self.state = state

    def tick(self, now: int | None = None) -> None:
        """Heartbeat producer; call from the board's periodic interrupt.  `now` is the
        handler's `hal.now_ns()` if it already read it (saves a clock read per tick)."""
        if self.heartbeat_period_ns <= 0:
            return
        if now is None:
            now = self.hal.now_ns()
        if now >= self.next_heartbeat_ns:
            self.hal.can_send(cm.HEARTBEAT_BASE + self.node_id, heartbeat_frame(self.state))
            # Keep the nominal grid (no drift from tick granularity) unless far behind.
            self.next_heartbeat_ns += self.heartbeat_period_ns
            if self.next_heartbeat_ns <= now:
                self.next_heartbeat_ns = now + self.heartbeat_period_ns

    def handle_frame(self, can_id: int, data: bytes) -> bool:
        """Consume an NMT frame addressed to this node (or all); True if it was one."""
        if can_id != cm.NMT_ID or len(data) < 2:
            return False
        command, node = _NMT_CODEC.unpack(bytes(data[:2]))
        if node not in (0, self.node_id):
            return True
        if command == cm.NMT_START:
            self.state = cm.STATE_OPERATIONAL
        elif command == cm.NMT_STOP:
            self.state = cm.STATE_STOPPED
        elif command == cm.NMT_PREOP:
            self.state = cm.STATE_PREOPERATIONAL
        elif command == cm.NMT_RESET_NODE:
            if self.on_reset_node is not None:
                self.on_reset_node()  # the firmware's reset calls self.reset()
            else:
                self.reset()
        elif command == cm.NMT_RESET_COMM:
            self.reset()
        return True


class NmtMaster:
    """NMT master and heartbeat consumer (the PC).

    Starts all nodes with one broadcast NMT Start once every expected node has sent its boot-up
    or `boot_timeout_ns` after `reset()`, whichever comes first.  A node that boots later (or
    reboots) is started individually.  A node whose heartbeat is missing for longer than
    `consumer_timeout_ns` is reported once as `heartbeat_lost` (and `heartbeat_restored` when
    it comes back); `lost` holds the currently missing nodes for the supervisor.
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
        self._last_seen_ns: dict[int, int] = {}
        self._reset_ns = 0

    def reset(self) -> None:
        self.started = False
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
        if state == cm.STATE_BOOTUP:
            if self.started:
                # Booted late or rebooted: it waits in pre-operational until told to start.
                self.hal.report("node_reboot", node=node, name=cm.NODE_NAMES.get(node))
                self.hal.can_send(cm.NMT_ID, nmt_frame(cm.NMT_START, node))
            self.booted.add(node)
        return True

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
