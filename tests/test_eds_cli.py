"""`robodoc-emu eds`: files canopen loads, PDO maps that cover each frame exactly as the DBC
export (cantools) lays it out; bad input is one line and exit code 2."""

from __future__ import annotations

import pytest

from harness.cli import main
from harness.dbc import dbc_text

canopen = pytest.importorskip("canopen")
cantools = pytest.importorskip("cantools")


def test_bad_node_is_one_line_exit_2(capsys) -> None:
    assert main(["eds", "ACC9"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "ACC9" in err[0]


def test_every_eds_loads_and_maps_its_frames_like_the_dbc(tmp_path) -> None:
    assert main(["eds", "all", "-o", str(tmp_path)]) == 0
    db = cantools.database.load_string(dbc_text(), "dbc")
    net = canopen.Network()
    seen = set()
    for node_id, name in ((1, "acc1"), (2, "acc2"), (3, "acc3"), (4, "sp"), (5, "pc")):
        node = net.add_node(node_id, str(tmp_path / f"{name}.eds"))
        node.tpdo.read(from_od=True)
        node.rpdo.read(from_od=True)
        for maps in (node.tpdo.map, node.rpdo.map):
            for m in maps.values():
                if not m.cob_id:
                    continue
                msg = db.get_message_by_frame_id(m.cob_id)
                assert m.length == 8 * msg.length, msg.name
                # every DBC signal sits where the EDS mapping puts it, with its length
                where = {v.name.split(".", 1)[1]: (v.offset, v.length) for v in m.map
                         if not v.name.startswith("Dummy")}
                assert where == {s.name: (s.start, s.length) for s in msg.signals}, msg.name
                seen.add((node_id, m.cob_id))
    # each ACC sends 2 and receives 2; the SP sends 3 and receives 3; the PC 6 / 9
    assert len(seen) == 3 * (2 + 2) + (3 + 3) + (6 + 9)
