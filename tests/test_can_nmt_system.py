"""NMT from an outside tool node in the whole emulated system: a Reset Node takes the boot
time on the wire, and the PC restarts the rebooted node and says so."""

from __future__ import annotations

from emulator.can.frame import Frame
from emulator.clock import ns
from emulator.config import SystemConfig
from emulator.system import build_system
from firmware.canopen import DEFAULT_RESET_NODE_NS


def test_reset_node_from_outside_takes_the_boot_time() -> None:
    system = build_system(SystemConfig(), 0)
    wire: list[tuple[int, int, bytes]] = []
    system.bus.add_listener(lambda m: wire.append(
        (m.timestamp_ns - system.bus.epoch_ns, m.arbitration_id, bytes(m.data))))
    tool = system.bus.attach("TOOL")
    t_cmd = ns(0.5)
    system.bus.call_at(t_cmd, lambda _e: tool.send(Frame(0x000, bytes([0x81, 2]))))
    system.run(ns(1.0))
    t_reset = next(t for t, i, d in wire if i == 0 and d == bytes([0x81, 2]))
    after = [(t, i, d) for t, i, d in wire if t > t_reset]
    boot = [t for t, i, d in after if i == 0x702 and d == b"\x00"]
    assert len(boot) == 1
    # ACC2's clock is within 1000 ppm and its servo tick 1 ms: the boot-up follows the boot
    # time at its first tick (plus the frame's own bit time, < 0.2 ms)
    assert DEFAULT_RESET_NODE_NS * 0.999 <= boot[0] - t_reset <= DEFAULT_RESET_NODE_NS + ns(0.0015)
    # silent in between: no PDO, no heartbeat from ACC2
    assert not [i for t, i, d in after if t < boot[0] and i in (0x182, 0x282, 0x702)]
    # the PC starts it again and says so
    start = [t for t, i, d in after if i == 0 and d == bytes([0x01, 2])]
    assert start and start[0] > boot[0]
    kinds = [(e.source, e.kind, e.details.get("reason")) for e in system.events.events
             if e.t_ns > t_reset]
    assert ("PC", "node_reboot", None) in kinds and ("PC", "nmt_restart", "rebooted") in kinds
    # the PC's own NMT supervision raises no fault with the servo off; the SP does flag the
    # ACC's missing positions (EMCY 0xFF20), which the PC faults on
    for e in system.events.events:
        if e.t_ns > t_reset and e.kind == "fault":
            assert (e.details["reason"], e.details.get("code")) == ("emcy", 0xFF20)
    # and its PDOs come back after the Start
    assert [t for t, i, d in after if i == 0x182 and t > start[0]]
