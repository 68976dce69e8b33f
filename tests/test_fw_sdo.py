"""SDO server, object dictionary, EMCY register/history and NMT reset timing, against the
CiA 301 byte layouts written out here (not the server's own encoder)."""

from __future__ import annotations

import struct

from fakehal import FakeBoardHal
from test_fw_acc import Sim

from firmware import canmatrix as cm
from firmware.acc import EMCY_FOLLOWING_ERROR
from firmware.canopen import NmtSlave, nmt_frame
from firmware.safety import SafetyConfig, SafetyFirmware


def upload_req(index: int, sub: int) -> bytes:
    return struct.pack("<BHB4x", 0x40, index, sub)


def seg_upload_req(toggle: int) -> bytes:
    return bytes([0x60 | (toggle << 4)]) + bytes(7)


def download_req(index: int, sub: int, payload: bytes) -> bytes:
    n = 4 - len(payload)
    return struct.pack("<BHB", 0x23 | (n << 2), index, sub) + payload.ljust(4, b"\0")


def abort_code(resp: bytes) -> int:
    assert resp[0] == 0x80, resp.hex()
    return struct.unpack("<I", resp[4:8])[0]


class Node:
    def __init__(self, node_id: int = 3) -> None:
        self.hal = FakeBoardHal()
        self.nmt = NmtSlave(node_id, self.hal, 100_000_000)
        self.nmt.reset()
        self.id = node_id

    def sdo(self, req: bytes) -> bytes | None:
        n = len(self.hal.sent)
        self.nmt.handle_frame(0x600 + self.id, req)
        out = [d for i, d in self.hal.sent[n:] if i == 0x580 + self.id]
        return out[0] if out else None

    def upload(self, index: int, sub: int) -> bytes:
        """Full client side: expedited or segmented, toggling, checking the size."""
        r = self.sdo(upload_req(index, sub))
        assert r is not None and r[0] & 0xE0 == 0x40, r
        assert struct.unpack("<HB", r[1:4]) == (index, sub)
        if r[0] & 0x02:  # expedited
            n = 4 - ((r[0] >> 2) & 3) if r[0] & 1 else 4
            return r[4:4 + n]
        size = struct.unpack("<I", r[4:8])[0]
        data, toggle = b"", 0
        while True:
            s = self.sdo(seg_upload_req(toggle))
            assert s is not None and s[0] >> 5 == 0 and (s[0] >> 4) & 1 == toggle
            data += s[1:8 - ((s[0] >> 1) & 7)]
            toggle ^= 1
            if s[0] & 1:
                assert len(data) == size
                return data


def test_expedited_upload_of_mandatory_objects() -> None:
    n = Node(3)
    assert n.upload(0x1000, 0) == bytes(4)
    assert n.upload(0x1001, 0) == b"\x00"
    assert n.upload(0x1017, 0) == struct.pack("<H", 100)
    assert n.upload(0x1018, 0) == b"\x04"
    assert struct.unpack("<I", n.upload(0x1018, 4))[0] == 3  # serial number = node id
    assert struct.unpack("<I", n.upload(0x1014, 0))[0] == 0x83
    assert struct.unpack("<II", n.upload(0x1200, 1) + n.upload(0x1200, 2)) == (0x603, 0x583)


def test_segmented_upload_of_the_device_name() -> None:
    n = Node(2)
    name = n.upload(0x1008, 0).decode("ascii")
    assert name.startswith("ROBODOC Axis Control Card 2") and len(name) > 7


def test_aborts_unknown_object_subindex_read_only_size_toggle_command() -> None:
    n = Node(1)
    assert abort_code(n.sdo(upload_req(0x5555, 0))) == 0x0602_0000
    assert abort_code(n.sdo(upload_req(0x1018, 9))) == 0x0609_0011
    assert abort_code(n.sdo(download_req(0x1018, 1, b"\1\0\0\0"))) == 0x0601_0002
    assert abort_code(n.sdo(download_req(0x1017, 0, b"\1\0\0\0"))) == 0x0607_0012
    assert abort_code(n.sdo(download_req(0x1017, 0, b"\1"))) == 0x0607_0013
    assert abort_code(n.sdo(bytes([0xA0]) + bytes(7))) == 0x0504_0001  # block upload
    r = n.sdo(upload_req(0x1008, 0))
    assert r[0] == 0x41
    assert abort_code(n.sdo(seg_upload_req(1))) == 0x0503_0000  # first toggle must be 0
    # the abort left no transfer behind: a segment request now is a protocol error too
    assert abort_code(n.sdo(seg_upload_req(0))) == 0x0504_0001
    assert n.upload(0x1000, 0) == bytes(4)  # and the server still works


def test_heartbeat_time_written_by_sdo_takes_effect() -> None:
    n = Node(2)
    r = n.sdo(download_req(0x1017, 0, struct.pack("<H", 25)))
    assert r == struct.pack("<BHB4x", 0x60, 0x1017, 0)
    start = len(n.hal.sent)
    for t in range(0, 1_000_000_001, 1_000_000):
        n.hal.t = t
        n.nmt.tick()
    hbs = [i for i, _ in n.hal.sent[start:] if i == 0x702]
    assert len(hbs) == 1_000 // 25 + 1  # t = 0, 25, ..., 1000 ms
    assert n.upload(0x1017, 0) == struct.pack("<H", 25)


def test_segmented_download() -> None:
    n = Node(2)
    r = n.sdo(struct.pack("<BHBI", 0x21, 0x1017, 0, 2))  # initiate, size indicated, 2 bytes
    assert r[0] == 0x60
    r = n.sdo(bytes([0x00 | (5 << 1) | 1]) + struct.pack("<H", 40) + bytes(5))  # t=0, n=5, c
    assert r[0] == 0x20
    assert n.nmt.heartbeat_period_ns == 40_000_000


def test_no_sdo_in_stopped() -> None:
    n = Node(3)
    n.nmt.handle_frame(0, nmt_frame(cm.NMT_STOP, 3))
    assert n.sdo(upload_req(0x1000, 0)) is None


def test_sp_stop_threshold_readable_not_writable() -> None:
    hal = FakeBoardHal()
    cfg = SafetyConfig()
    sp = SafetyFirmware(cfg, hal)
    n = Node.__new__(Node)
    n.hal, n.nmt, n.id = hal, sp.nmt, cm.NODE_SP
    hal.read_redundant_encoder = lambda i: 0
    hal.set_relay_permit = lambda on: None
    hal.dpm_write = lambda a, w: None
    sp.on_reset()
    raw = struct.unpack("<H", n.upload(0x2200, 1))[0]
    assert raw == round(20 * 4.4482216152605 / 0.01)
    assert abort_code(n.sdo(download_req(0x2200, 1, struct.pack("<H", 1)))) == 0x0601_0002


def test_emcy_register_history_and_reset() -> None:
    sim = Sim()
    sim.boot()
    n = Node.__new__(Node)
    n.hal, n.nmt, n.id = sim, sim.fw.nmt, 1
    sim.timestamp_sends = False
    sim.sent.clear()
    sim.blocked[0] = True
    sim.run(1_000_000_000, lambda t: (t * 0.3, 0.0))
    emcy = [d for i, d in sim.sent if i == 0x81]
    assert len(emcy) == 1 and emcy[0][2] == 0x81  # register: generic + manufacturer
    assert n.upload(0x1001, 0) == b"\x81"
    assert n.upload(0x1003, 0) == b"\x01"
    assert struct.unpack("<I", n.upload(0x1003, 1))[0] == EMCY_FOLLOWING_ERROR
    sim.blocked[0] = False
    sim.frame("ACC1_CONTROL", 1, 1, 1, 2)  # fault reset edge
    last = [d for i, d in sim.sent if i == 0x81][-1]
    assert last[:3] == b"\x00\x00\x00"  # EMCY 0x0000, register now 0
    assert n.upload(0x1001, 0) == b"\x00"
    assert n.upload(0x1003, 0) == b"\x01"  # the history stays until cleared
    assert abort_code(n.sdo(download_req(0x1003, 0, b"\x02"))) == 0x0609_0030
    assert n.sdo(download_req(0x1003, 0, b"\x00"))[0] == 0x60
    assert n.upload(0x1003, 1) == bytes(4)


def test_position_pdo_image_readable_by_sdo() -> None:
    sim = Sim(q0=(0.25, -0.5))
    sim.boot()
    n = Node.__new__(Node)
    n.hal, n.nmt, n.id = sim, sim.fw.nmt, 1
    sim.timestamp_sends = False
    sim.sent.clear()
    sim.run(40_000_000)
    pos = [d for i, d in sim.sent if i == 0x181][-1]
    assert n.upload(0x2000, 1) + n.upload(0x2000, 2) == pos
    assert struct.unpack("<i", n.upload(0x2000, 1))[0] == round(0.25 / 1e-6)


def test_reset_node_takes_the_boot_time() -> None:
    sim = Sim()
    sim.boot()
    sim.run(50_000_000)
    t0 = sim.t
    sim.fw.on_frame(0, nmt_frame(cm.NMT_RESET_NODE, 1))
    assert sim.amp == [False, False]
    sim.run(t0 + 200_000_000)
    boot = [t for t, i, d in sim.sent if i == 0x701 and d == b"\x00" and t > t0]
    assert len(boot) == 1
    # first servo tick at or after the boot time (ticks every 1 ms)
    assert t0 + sim.fw.nmt.reset_node_ns <= boot[0] < t0 + sim.fw.nmt.reset_node_ns + 1_000_000
    assert not [i for t, i, d in sim.sent if t0 < t < boot[0]]
