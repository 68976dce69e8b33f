"""Live mode bridged to python-can's `virtual` and `udp_multicast` (loopback) interfaces.

The outside side is a plain python-can bus; what it sees is compared with the run's own
trace (every frame on the emulated bus, written by the bus listener).  The outside runs
the same script on every interface: once it has seen ACC2's PDOs for a while it sends an NMT
Stop to ACC2 and a burst of 200 frames, and it records everything it receives.

On `udp_multicast` the outside is another process, as it is in use (a candump, a CANopen
tool on the host), on a port of its own; the kernel's drop counters of both sockets
(/proc/net/udp) must stay 0, so the equality of the streams is the bridge's doing, not luck.
"""

from __future__ import annotations

import io
import json
import os
import socket
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path

import can
import pytest

from emulator.clock import ns
from emulator.config import SystemConfig
from emulator.system import build_system
from harness.live import LiveOptions, LiveSession

pytestmark = pytest.mark.slow
SIM_S = 1.0
FACTOR = 2.0  # faster than the emulator runs here (about 0.7): it is behind all the time


GROUP = "239.74.163.2"  # python-can's UdpMulticastBus.DEFAULT_GROUP_IPv4
N_BURST = 200


def udp_drops(fileno: int) -> int | None:
    """The kernel's drop counter of a UDP socket (Linux /proc/net/udp, found by inode)."""
    inode = str(os.fstat(fileno).st_ino)
    try:
        with open("/proc/net/udp") as f:
            rows = [line.split() for line in f.readlines()[1:]]
    except OSError:
        return None
    return next((int(r[12]) for r in rows if r[9] == inode), None)


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("", 0))
        return s.getsockname()[1]


def outside_script(bus: can.BusABC, got: list[can.Message], quiet_s: float,
                   stop: threading.Event) -> None:
    """The outside party: record, act after >10 ACC2 PDOs, end after ``quiet_s`` without a
    frame once it has acted (or when ``stop`` is set)."""
    acted = False
    while not stop.is_set():
        m = bus.recv(quiet_s if acted else 0.05)
        if m is None:
            if acted:
                return
            continue
        got.append(m)
        if not acted and sum(g.arbitration_id == 0x182 for g in got) > 10:
            bus.send(can.Message(arbitration_id=0x000, data=bytes([0x02, 0x02]),
                                 is_extended_id=False))  # NMT Stop to ACC2
            for i in range(N_BURST):  # a burst while the emulation is behind
                bus.send(can.Message(arbitration_id=0x6F0, data=i.to_bytes(2, "little"),
                                     is_extended_id=False))
            acted = True


# The udp outside process: the same script, its frames as JSON lines, then its drop count.
_UDP_OUTSIDE = f"""
import json, os, sys, threading
import can
sys.path.insert(0, {str(Path(__file__).parent)!r})
from test_live_bridge import outside_script, udp_drops
bus = can.Bus(interface="udp_multicast", channel={GROUP!r}, port=int(sys.argv[1]))
print("ready", flush=True)
got = []
outside_script(bus, got, 1.5, threading.Event())
for m in got:
    print(json.dumps([m.arbitration_id, bytes(m.data).hex()]))
print(json.dumps(["drops", udp_drops(bus.fileno())]))
bus.shutdown()
"""


def _emulate(spec: str, drops: dict[str, int | None] | None = None) -> list[can.Message]:
    """Run until the burst is in; ``drops["bridge"]``: the udp bridge socket's drop count."""
    system = build_system(SystemConfig(), 0)
    trace: list[can.Message] = []
    system.bus.add_listener(lambda m: trace.append(m) if not m.is_error_frame else None)
    session = LiveSession(system, LiveOptions(True, FACTOR, (spec,)), io.StringIO())

    def until_burst_in(env):  # at least SIM_S, then until the burst is in (loaded machines)
        yield env.timeout(ns(SIM_S))
        while sum(m.arbitration_id == 0x6F0 for m in trace) < N_BURST and env.now < ns(20):
            yield env.timeout(ns(0.05))
        yield env.timeout(ns(0.2))

    try:
        session.run(system.env.process(until_burst_in(system.env)))
    finally:
        if drops is not None:
            session.runner.finish()  # every frame out, then read the counter
            drops["bridge"] = udp_drops(session.bridges[0].bus.fileno())
        session.close()
    return trace


def _run_in_process(interface: str) -> tuple[list[can.Message], list[tuple[int, bytes]]]:
    if interface == "socketcan":
        if not Path("/sys/class/net/vcan0").exists():
            pytest.skip("no vcan0 (sudo ip link add dev vcan0 type vcan; ip link set vcan0 up)")
        spec, outside = "socketcan:vcan0", can.Bus(interface="socketcan", channel="vcan0")
    else:
        channel = f"robodoc-test-{uuid.uuid4().hex[:8]}"
        spec, outside = f"virtual:{channel}", can.Bus(interface="virtual", channel=channel)
    got: list[can.Message] = []
    stop = threading.Event()
    t = threading.Thread(target=outside_script, args=(outside, got, 0.3, stop), daemon=True)
    t.start()
    try:
        trace = _emulate(spec)
    finally:
        time.sleep(0.3)
        stop.set()
        t.join()
        outside.shutdown()
    return trace, [_key(m) for m in got]


def _run_udp(monkeypatch: pytest.MonkeyPatch) -> tuple[list[can.Message],
                                                        list[tuple[int, bytes]],
                                                        dict[str, int | None]]:
    port = _free_udp_port()
    # python-can's CAN_CONFIG gives the bridge this port too: another run on this host, on
    # the default port, would otherwise join this test's bus.
    monkeypatch.setenv("CAN_CONFIG", json.dumps({"port": port}))
    try:
        can.Bus(interface="udp_multicast", channel=GROUP).shutdown()
    except Exception as exc:  # noqa: BLE001 - no multicast route in this sandbox
        pytest.skip(f"udp_multicast loopback unavailable: {exc}")
    child = subprocess.Popen([sys.executable, "-c", _UDP_OUTSIDE, str(port)],
                             stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout is not None and child.stdout.readline().strip() == "ready"
        drops: dict[str, int | None] = {}
        trace = _emulate(f"udp_multicast:{GROUP}", drops)
        out, _ = child.communicate(timeout=60)
    finally:
        child.kill()
    rows = [json.loads(line) for line in out.splitlines()]
    got = [(i, bytes.fromhex(d)) for i, d in rows[:-1]]
    assert rows[-1][0] == "drops"
    drops["outside"] = rows[-1][1]
    return trace, got, drops


def _key(m: can.Message) -> tuple[int, bytes]:
    return m.arbitration_id, bytes(m.data)


@pytest.mark.parametrize("interface", ["virtual", "udp_multicast", "socketcan"])
def test_outside_frames_enter_and_every_frame_goes_out_in_order(
        interface: str, monkeypatch: pytest.MonkeyPatch) -> None:
    if interface == "udp_multicast":
        trace, got, drops = _run_udp(monkeypatch)
    else:
        trace, got = _run_in_process(interface)
        drops = {}
    stop_acc2 = (0x000, bytes([0x02, 0x02]))
    burst = [(0x6F0, i.to_bytes(2, "little")) for i in range(N_BURST)]
    keys = [_key(m) for m in trace]
    # the burst arrived in full, in order, after the Stop
    i_stop = keys.index(stop_acc2)
    assert [k for k in keys if k[0] == 0x6F0] == burst
    assert keys.index(burst[0]) > i_stop
    # ACC2 stopped its PDOs (at most one already queued) and says so in its heartbeat
    after = keys[i_stop + 1:]
    assert sum(1 for k in after if k[0] == 0x182) <= 1
    assert (0x702, bytes([0x04])) in after
    assert sum(1 for k in keys[:i_stop] if k[0] == 0x182) > 10
    # every emulated frame (not the outside's own) reached the outside, in order
    own = {stop_acc2, *burst}
    emulated = [k for k in keys if k not in own]
    assert [k for k in got if k not in own] == emulated
    # no datagram was lost on the way (a counter of the kernel, where it has one)
    assert all(v in (0, None) for v in drops.values()), drops
