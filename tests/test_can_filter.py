"""CAN acceptance filters: the controller wakes its node only for the frames it accepts, and
the ACC's and SP's filters drop only frames their firmware would have ignored anyway."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import simpy

import firmware.canmatrix as cm
from emulator.can import CanBus, Frame
from firmware.canopen import nmt_frame
from firmware.safety import SafetyFirmware
from tests.test_fw_acc import Sim
from tests.test_fw_safety import CFG, Hal


def test_filtered_frames_are_acknowledged_and_counted_but_not_delivered() -> None:
    env = simpy.Environment()
    bus = CanBus(env)
    got: list[Frame] = []
    everything: list[Frame] = []
    tx = bus.attach("TX")
    rx = bus.attach("RX", on_receive=lambda f, t: got.append(f))
    bus.attach("ALL", on_receive=lambda f, t: everything.append(f))
    rx.accept = frozenset({0x181, 0x080})
    rx.rec = 10  # each good reception counts REC down, filtered or not
    sent = [Frame(0x181, b"\x01"), Frame(0x182, b"\x02"), Frame(0x181, b"\x03", extended=True),
            Frame(0x080), Frame(0x7FF, b"\x04")]
    for f in sent:
        assert tx.send(f)
    env.run()
    assert sorted(everything, key=repr) == sorted(sent, key=repr)
    # In bus order, the standard 0x080 and 0x181 only: the extended 0x181 is not accepted.
    assert got == [f for f in everything if not f.extended and f.can_id in (0x080, 0x181)]
    assert len(got) == 2
    assert rx.rx_ok == len(sent) and rx.rec == 10 - len(sent)
    assert tx.tx_ok == len(sent)  # every frame was acknowledged


def _run_twins(make: Callable[[], Any], drive: Callable[[Any], None],
               feed: Callable[[Any, int, bytes], None], accepted: Callable[[Any], Any],
               outputs: Callable[[Any], Any]) -> None:
    """Two identical nodes; one also gets every standard id its filter rejects (with several
    payloads) between the same driving steps: their outputs must be identical."""
    a, b = make(), make()
    drive(a)
    drive(b)
    acc = accepted(a)
    assert acc is not None and acc == accepted(b)
    rejected = [i for i in range(0x800) if i not in acc]
    assert len(rejected) > 2000
    for payload in (b"", b"\x01", bytes(range(1, 9)), b"\xff" * 8, b"\x05\x7f"):
        for can_id in rejected:
            feed(a, can_id, payload)
        drive(a)
        drive(b)
    assert outputs(a) == outputs(b)


def test_acc_filter_rejects_only_frames_the_firmware_ignores() -> None:
    def make() -> Sim:
        sim = Sim()
        sim.boot()
        return sim

    def drive(sim: Sim) -> None:
        sim.run(sim.t + 60_000_000, lambda t: (0.1 * t, -0.05 * t))

    def feed(sim: Sim, can_id: int, data: bytes) -> None:
        sim.fw.on_frame(can_id, data)

    def outputs(sim: Sim) -> Any:
        return sim.sent, sim.dac_writes, sim.reports, sim.q, sim.fw.nmt.state

    _run_twins(make, drive, feed, lambda s: s.accepted, outputs)


def test_sp_filter_rejects_only_frames_the_firmware_ignores() -> None:
    def make() -> tuple[SafetyFirmware, Hal]:
        hal = Hal()
        sp = SafetyFirmware(CFG, hal)
        sp.on_reset()
        sp.on_frame(cm.NMT_ID, nmt_frame(cm.NMT_START, 0))
        return sp, hal

    def drive(node: tuple[SafetyFirmware, Hal]) -> None:
        sp, hal = node
        for k in range(40):
            hal.t += 1_000_000
            sp.on_sample((10 * k, -5, 40, 3, -2, 1))
            if k % 10 == 0:
                sp.on_frame(cm.SYNC_ID, b"\x01")

    def feed(node: tuple[SafetyFirmware, Hal], can_id: int, data: bytes) -> None:
        node[0].on_frame(can_id, data)

    def outputs(node: tuple[SafetyFirmware, Hal]) -> Any:
        sp, hal = node
        # _hb_ns: when each ACC's heartbeat was last seen (what the silence watch reads)
        return (hal.sent, hal.reports, hal.mem, hal.permit, sp.status_word(bool(hal.power)),
                sp.nmt.state, dict(sp._hb_ns))

    _run_twins(make, drive, feed, lambda n: n[1].accepted, outputs)
