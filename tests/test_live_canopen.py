"""The `canopen` library as an outside master on a live emulation (the `robodoc` python-can
interface): EDS files from `robodoc-emu eds`, SDO, NMT, PDO decoding through the EDS mapping.

Expectations come from the EDS files as canopen parsed them, the CAN matrix decoded by
cantools from the DBC export (an independent decoder), and the plant's initial pose.
"""

from __future__ import annotations

import math
import time

import pytest

canopen = pytest.importorskip("canopen")
cantools = pytest.importorskip("cantools")

from emulator.config import SystemConfig  # noqa: E402
from firmware import canmatrix as cm  # noqa: E402
from harness.dbc import dbc_text  # noqa: E402
from harness.eds import eds_text, node_dictionaries  # noqa: E402

pytestmark = pytest.mark.slow
FACTOR = 0.25  # well below what the emulator achieves on a loaded 2-core machine


def _wait(cond, timeout_s: float = 20.0) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(0.02)
    return False


def _sim_wait(bus, dt_ns: int) -> None:
    """Until ``dt_ns`` more simulated time has been computed and handed out."""
    env = bus.system.env
    t = env.now
    assert _wait(lambda: env.now >= t + dt_ns)
    time.sleep(0.2 + bus.emulation.runner.slice_ns / FACTOR / 1e9)  # the emitter's lag


def _events(bus, kind: str) -> list:
    return [e for e in list(bus.system.events.events) if e.kind == kind]


def test_canopen_master_sdo_nmt_pdo(tmp_path) -> None:
    files = {}
    for node_id, d in node_dictionaries().items():
        path = tmp_path / f"{d.name.lower()}.eds"
        path.write_text(eds_text(d), encoding="ascii", newline="")
        files[node_id] = path
    db = cantools.database.load_string(dbc_text(), "dbc")
    network = canopen.Network()
    network.connect(interface="robodoc", channel="idle", factor=FACTOR)
    try:
        bus = network.bus
        nodes = {n: network.add_node(n, str(p)) for n, p in files.items()}
        for node in nodes.values():
            # canopen waits 0.3 s of wall time; on a loaded machine the paced emulation can
            # fall that far behind (it reports lateness, it does not fail)
            node.sdo.RESPONSE_TIMEOUT = 5.0
        assert _wait(lambda: all(nodes[n].nmt.state == "OPERATIONAL" for n in (1, 2, 3, 4)))

        # 0x1018 and 0x1017 from every node, against the EDS the library loaded
        for n, node in nodes.items():
            od = node.object_dictionary
            for sub in (1, 2, 3, 4):
                assert node.sdo[0x1018][sub].raw == od[0x1018][sub].default
            assert node.sdo[0x1018][4].raw == n
            assert node.sdo[0x1017].raw == od[0x1017].default == 100

        # segmented upload (the device name is longer than 4 bytes)
        name = nodes[3].sdo[0x1008].raw
        assert len(name) > 4 and name == nodes[3].object_dictionary[0x1008].default
        # abort on an unknown object
        with pytest.raises(canopen.SdoAbortedError) as exc:
            nodes[1].sdo.upload(0x5555, 0)
        assert exc.value.code == 0x0602_0000
        # the SP's stop threshold: readable, not writable
        stop = nodes[4].sdo[0x2200][1]
        assert stop.raw * 0.01 == pytest.approx(SystemConfig().sp.firmware.stop_threshold_n,
                                                abs=0.005)
        with pytest.raises(canopen.SdoAbortedError) as exc:
            stop.raw = 1
        assert exc.value.code == 0x0601_0002

        # a PDO decoded through the EDS mapping, checked by cantools and the initial pose
        acc1 = nodes[1]
        acc1.tpdo.read()  # communication and mapping parameters by SDO from the node ...
        by_sdo = {n: (m.cob_id, [(v.index, v.subindex, v.length) for v in m.map])
                  for n, m in acc1.tpdo.map.items()}
        acc1.tpdo.read(from_od=True)  # ... the same as in its EDS
        assert by_sdo == {n: (m.cob_id, [(v.index, v.subindex, v.length) for v in m.map])
                          for n, m in acc1.tpdo.map.items()}
        pdo = acc1.tpdo[1]
        assert pdo.cob_id == 0x181
        assert pdo.wait_for_reception(timeout=5.0) is not None
        data = bytes(pdo.data)
        theta2_raw = pdo["ACC1_POSITION.theta2_pos"].raw
        ref = db.decode_message(0x181, data, scaling=False)
        assert pdo["ACC1_POSITION.theta1_pos"].raw == ref["theta1_pos"]
        assert theta2_raw == ref["theta2_pos"]
        q0 = SystemConfig().plant.initial_q
        assert theta2_raw * cm.ROT_SCALE == pytest.approx(q0[1], abs=1e-3)
        assert math.pi / 2 == pytest.approx(q0[1])

        # NMT Stop of ACC1 by the outside master: its PDOs stop, its heartbeat says so,
        # and the PC reports it (node_state) without restarting it (that waits for the
        # operator's FaultReset).
        seen: list[float] = []
        network.subscribe(0x181, lambda _id, _d, ts: seen.append(ts))
        assert _wait(lambda: len(seen) >= 2)
        acc1.nmt.state = "STOPPED"
        assert _wait(lambda: acc1.nmt.state == "STOPPED")
        assert _wait(lambda: any(e.details.get("state") == "Stopped"
                                 for e in _events(bus, "node_state")))
        n_at_stop = len(seen)
        _sim_wait(bus, 100_000_000)
        # at most the frames already on their way when the Stop arrived
        assert len(seen) - n_at_stop <= 1
        n_after = len(seen)
        _sim_wait(bus, 200_000_000)  # 11 more SYNC periods: nothing
        assert len(seen) == n_after
        assert not _events(bus, "nmt_restart")
        # The PC itself does not fault with the servo off; the SP sees the ACC's positions
        # missing and flags it (EMCY 0xFF20), which the PC's supervisor does fault on.
        for e in _events(bus, "fault"):
            assert (e.details["reason"], e.details.get("node"),
                    e.details.get("code")) == ("emcy", cm.NODE_SP, 0xFF20)
        # the outside master starts it again: PDOs resume, the PC notes it
        acc1.nmt.state = "OPERATIONAL"
        assert _wait(lambda: len(seen) > n_after)
        assert _wait(lambda: any(e.details.get("state") == "Operational"
                                 for e in _events(bus, "node_state")))
    finally:
        network.disconnect()
