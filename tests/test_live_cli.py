"""`run` live options on the command line: the candump stream is the trace, bad options are
one line and exit code 2."""

from __future__ import annotations

import json

import pytest

from harness.cli import main


@pytest.mark.parametrize("argv, word", [
    (["--factor", "0", "--realtime"], "--factor"),
    (["--factor", "2"], "--factor"),
    (["--bridge", "virtual"], "--bridge"),
    (["--bridge", "nosuchinterface:x"], "--bridge"),
])
def test_bad_live_options(argv, word, tmp_path, capsys) -> None:
    assert main(["run", "move", "--out", str(tmp_path), "--max-sim-s", "0.05", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and word in err[0], err


@pytest.mark.parametrize("realtime", [False, True])
def test_candump_stream_is_the_trace(realtime, tmp_path) -> None:
    out = tmp_path / "run"
    stream = tmp_path / "stream.log"
    extra = ["--realtime", "--factor", "5"] if realtime else []
    main(["run", "move", "--out", str(out), "--max-sim-s", "0.3", "--candump", str(stream),
          *extra])
    assert stream.read_bytes() == (out / "trace.log").read_bytes()
    assert stream.stat().st_size > 1000
    live = json.loads((out / "summary.json").read_text())["live"]
    assert live["realtime"] is realtime and live["candump"] == str(stream)
    if realtime:
        assert live["factor"] == 5 and live["achieved_factor"] > 0 and live["samples"] > 0
