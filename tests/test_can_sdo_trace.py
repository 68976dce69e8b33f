"""SDO traffic in a whole emulated system, from a client node on the bus, and tshark's CANopen
dissector on its trace: SDO frames named, none malformed."""

from __future__ import annotations

import shutil
import struct
import subprocess

import pytest

from emulator.can.frame import Frame
from emulator.clock import ns
from emulator.config import SystemConfig
from emulator.system import build_system
from harness.tracewriter import TraceWriter

REQUESTS = [  # (node, first request, segmented upload follows)
    (1, struct.pack("<BHB4x", 0x40, 0x1018, 1), False),  # expedited upload
    (2, struct.pack("<BHB4x", 0x40, 0x1008, 0), True),  # segmented upload (device name)
    (3, struct.pack("<BHB4x", 0x40, 0x5555, 0), False),  # unknown object: abort
    (4, struct.pack("<BHBH2x", 0x2B, 0x1017, 0, 100), False),  # expedited download
    (5, struct.pack("<BHB4x", 0x40, 0x1017, 0), False),  # the PC answers too
]


def _run_with_sdo_client(tmp_path):
    system = build_system(SystemConfig(), 0)
    path = tmp_path / "sdo.pcap"
    writer = TraceWriter(path)
    system.bus.add_listener(writer)
    responses: dict[int, list[bytes]] = {n: [] for n, _, _ in REQUESTS}
    state = {"toggle": 0}
    client = None

    def on_frame(frame: Frame, _t: int) -> None:
        node = frame.can_id - 0x580
        if node not in responses:
            return
        responses[node].append(frame.data)
        if node == 2 and frame.data[0] >> 5 in (0, 2) and not (
                frame.data[0] >> 5 == 0 and frame.data[0] & 1):
            if frame.data[0] >> 5 == 2 and frame.data[0] & 0x02:
                return  # expedited after all
            client.send(Frame(0x602, bytes([0x60 | (state["toggle"] << 4)]) + bytes(7)))
            state["toggle"] ^= 1

    client = system.bus.attach("TOOL", on_receive=on_frame)
    for k, (node, req, _seg) in enumerate(REQUESTS):
        system.bus.call_at(ns(0.3) + k * ns(0.01),
                           lambda _e, n=node, r=req: client.send(Frame(0x600 + n, r)))
    system.run(ns(0.5))
    writer.close()
    return path, responses


def test_sdo_in_the_emulated_system(tmp_path) -> None:
    _path, resp = _run_with_sdo_client(tmp_path)
    (r1,) = resp[1]
    assert r1[0] == 0x43 and struct.unpack("<I", r1[4:8])[0] == 0x0000_1992
    first, *segs = resp[2]
    size = struct.unpack("<I", first[4:8])[0]
    assert first[0] == 0x41 and segs and segs[-1][0] & 1
    name = b"".join(s[1:8 - ((s[0] >> 1) & 7)] for s in segs)
    assert len(name) == size and name.startswith(b"ROBODOC Axis Control Card 2")
    (r3,) = resp[3]
    assert r3[0] == 0x80 and struct.unpack("<I", r3[4:8])[0] == 0x0602_0000
    (r4,) = resp[4]
    assert r4[0] == 0x60
    (r5,) = resp[5]
    assert r5[0] == 0x4B and struct.unpack("<H", r5[4:6])[0] == 100


@pytest.mark.skipif(shutil.which("tshark") is None,
                    reason="tshark not installed (apt-get install tshark)")
def test_tshark_canopen_dissector_names_sdo_frames(tmp_path) -> None:
    path, resp = _run_with_sdo_client(tmp_path)
    # requests: the five first ones and one per segment; then every response
    n_sdo = len(REQUESTS) + (len(resp[2]) - 1) + sum(len(v) for v in resp.values())
    res = subprocess.run(["tshark", "-r", str(path), "-d", "can.subdissector,canopen",
                          "-T", "fields", "-e", "can.id", "-e", "_ws.col.Info",
                          "-e", "_ws.malformed"],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    rows = [ln.split("\t") for ln in res.stdout.splitlines()]
    assert rows and not [r for r in rows if len(r) > 2 and r[2]], "malformed frames"
    sdo = [r for r in rows if 0x580 < int(r[0], 0) < 0x680]
    assert len(sdo) == n_sdo
    assert all(r[1].startswith("Default-SDO") for r in sdo), {r[1] for r in sdo}
    info = " ".join(r[1] for r in sdo)
    for what in ("Initiate upload response", "Upload segment", "Abort transfer",
                 "Initiate download response"):
        assert what in info, what
