"""DBC export and the generated CAN-matrix page."""

from __future__ import annotations

import random
from pathlib import Path

import cantools
import pytest
from test_trace_roundtrip import run_cli

from firmware import canmatrix as cm
from harness.dbc import can_matrix_markdown, dbc_text

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def db() -> cantools.database.can.Database:
    return cantools.database.load_string(dbc_text(), "dbc")


def _random_raw(sig: cm.Signal, rng: random.Random) -> int:
    lo = -(1 << (sig.length - 1)) if sig.signed else 0
    hi = (1 << (sig.length - 1)) - 1 if sig.signed else (1 << sig.length) - 1
    return rng.choice([lo, hi, 0, rng.randint(lo, hi)])


def test_every_matrix_message_present_with_length_and_sender(db):
    assert sorted(m.frame_id for m in db.messages) == sorted(cm.BY_ID)
    for m in cm.MESSAGES:
        d = db.get_message_by_frame_id(m.frame_id)
        assert (d.name, d.length, d.senders, d.is_extended_frame) == \
            (m.name, m.length, [m.sender], False)
        assert d.cycle_time == m.cycle_time_ms
    assert [n.name for n in db.nodes] == ["PC", "ACC1", "ACC2", "ACC3", "SP"]


def test_cycle_time_written_as_genmsgcycletime():
    text = dbc_text()
    assert 'BA_DEF_ BO_  "GenMsgCycleTime"' in text
    assert f'BA_ "GenMsgCycleTime" BO_ {cm.SYNC_ID} 18;' in text


def test_signal_attributes(db):
    for m in cm.MESSAGES:
        d = db.get_message_by_frame_id(m.frame_id)
        for s in m.signals:
            ds = d.get_signal_by_name(s.name)
            assert (ds.start, ds.length, ds.is_signed, ds.byte_order) == \
                (s.start, s.length, s.signed, "little_endian")
            assert ds.scale == s.scale and ds.offset == s.offset
            assert (ds.unit or "") == s.unit
            assert (ds.comment or "") == s.comment
            assert dict(ds.choices or {}) == dict(s.choices)


def test_firmware_packed_frames_decode_to_raw_times_scale(db):
    rng = random.Random(7)
    for m in cm.MESSAGES:
        d = db.get_message_by_frame_id(m.frame_id)
        for _ in range(20):
            raw = [_random_raw(s, rng) for s in m.signals]
            data = m.codec.pack(*raw)
            decoded = d.decode(data, decode_choices=False, scaling=True)
            for s, r in zip(m.signals, raw, strict=True):
                assert decoded[s.name] == pytest.approx(r * s.scale + s.offset, rel=1e-12,
                                                        abs=1e-12), (m.name, s.name)
            # and back: cantools encodes the same bytes the firmware packed
            assert d.encode(decoded, scaling=True) == data
            assert m.codec.unpack(d.encode(d.decode(data, scaling=False), scaling=False)) \
                == tuple(raw)


def test_markdown_page_is_generated_text():
    page = (ROOT / "docs" / "can-matrix.md").read_text(encoding="utf-8")
    assert page == can_matrix_markdown(), \
        "docs/can-matrix.md is stale: run robodoc-emu dbc --markdown -o docs/can-matrix.md"
    for m in cm.MESSAGES:
        assert f"0x{m.frame_id:03X} {m.name}" in page


def test_cli_writes_dbc_and_markdown(tmp_path, capsys):
    out = tmp_path / "robodoc.dbc"
    assert run_cli(["dbc", "-o", str(out)]) == 0
    assert cantools.database.load_file(str(out)).get_message_by_name("SYNC").frame_id == 0x80
    assert run_cli(["dbc"]) == 0
    assert capsys.readouterr().out == dbc_text()
    assert run_cli(["dbc", "--markdown"]) == 0
    assert capsys.readouterr().out == can_matrix_markdown()


def test_cli_unwritable_output(tmp_path, capsys):
    assert run_cli(["dbc", "-o", str(tmp_path / "no" / "such" / "x.dbc")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "cannot write" in err
