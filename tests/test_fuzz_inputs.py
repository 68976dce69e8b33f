"""Fuzzed user input: trace files of every readable format (truncated, garbage, huge lines,
wrong extension), scenario TOML files and `--set` values.  Every one either works or ends
with exit code 2 and one line naming the problem: never a traceback, never a hang.

Example counts follow the hypothesis profile (tests/conftest.py).
"""

from __future__ import annotations

import contextlib
import io
import signal
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_trace_roundtrip import synthetic

from emulator.config import SystemConfig
from emulator.system import build_system
from harness.cli import main
from harness.config import apply_overrides, flatten
from harness.errors import UsageError
from harness.trace import READABLE
from harness.tracewriter import TraceWriter

WRITABLE = (".log", ".asc", ".blf", ".csv", ".pcap")
KEYS = sorted(flatten(SystemConfig()))
TMP = settings(suppress_health_check=[HealthCheck.function_scoped_fixture])


@contextlib.contextmanager
def time_limit(seconds: float):
    """Fail instead of hanging (SIGALRM: main thread, POSIX)."""
    def expired(_signum: int, _frame: Any) -> None:
        raise TimeoutError(f"no answer within {seconds} s")

    old = signal.signal(signal.SIGALRM, expired)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def run_cli(*argv: str, limit_s: float = 60.0) -> tuple[int, str, str]:
    """Exit code, stdout and stderr of `robodoc-emu argv`; any exception escapes (a test
    failure: the user would have seen a traceback)."""
    out, err = io.StringIO(), io.StringIO()
    with time_limit(limit_s), contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = main(list(argv))
        except SystemExit as exc:  # argparse
            rc = int(exc.code or 0)
    return rc, out.getvalue(), err.getvalue()


def assert_clean(rc: int, err: str, command: str) -> None:
    """Success, or exit 2 with exactly one line saying what was wrong."""
    if rc == 0:
        return
    lines = err.strip().splitlines()
    assert rc == 2, (rc, err)
    assert len(lines) == 1 and lines[0].startswith(f"robodoc-emu {command}: error: "), err
    assert "Traceback" not in err


@pytest.fixture(scope="module")
def valid_traces(tmp_path_factory) -> dict[str, bytes]:
    """One valid trace per writable format, from the round-trip tests' synthetic frames."""
    d = tmp_path_factory.mktemp("valid")
    out = {}
    for ext in WRITABLE:
        path = d / f"t{ext}"
        with TraceWriter(path) as w:
            for m in synthetic():
                w(m)
        out[ext] = path.read_bytes()
    return out


MUTATIONS = ("truncate", "garbage", "flip", "huge_line", "empty", "binary_noise")


@TMP
@given(src=st.sampled_from(WRITABLE), ext=st.sampled_from(READABLE),
       how=st.sampled_from(MUTATIONS), at=st.floats(0.0, 1.0), noise=st.binary(max_size=64),
       mode=st.sampled_from(((), ("--stats",), ("--decode",))))
def test_corrupt_traces(tmp_path, valid_traces, src, ext, how, at, noise, mode):
    """A trace of any format, damaged and given any readable extension (the wrong one too)."""
    data = valid_traces[src]
    cut = int(len(data) * at)
    if how == "truncate":
        data = data[:cut]
    elif how == "garbage":
        data = data[:cut] + noise + data[cut:]
    elif how == "flip":
        data = bytes(b ^ 0xFF if i % 7 == 3 else b for i, b in enumerate(data[:cut])) + \
            data[cut:]
    elif how == "huge_line":
        data = data[:cut] + b"(1767225600.000000) can0 " + b"A" * 2_000_000 + b"\n" + data[cut:]
    elif how == "empty":
        data = b""
    else:
        data = noise * 50
    path = tmp_path / f"fuzz{ext}"
    path.write_bytes(data)
    rc, _, err = run_cli("trace", str(path), *mode)
    assert_clean(rc, err, "trace")


@pytest.mark.parametrize("name", ["noext", "t.txt", "t.LOG.bak", "dir.log"])
def test_trace_wrong_or_missing_file(tmp_path, name):
    path = tmp_path / name
    if name == "dir.log":
        path.mkdir()
    else:
        path.write_text("(1767225600.000000) can0 181#01 R\n")
    rc, _, err = run_cli("trace", str(path))
    assert rc == 2 and len(err.strip().splitlines()) == 1


TOML_VALUES = st.recursive(
    st.sampled_from(["true", "false"]) | st.integers(-2**70, 2**70).map(str)
    | st.floats().map(repr)
    | st.text(max_size=20).map(lambda s: '"' + s.replace("\\", "\\\\").replace('"', '\\"')
                                + '"'),
    lambda inner: st.lists(inner, max_size=4).map(lambda xs: "[" + ", ".join(xs) + "]"),
    max_leaves=6)


@TMP
@given(scenario=st.sampled_from(['"move"', '"nope"', "3", '"loop"']),
       extra=st.lists(st.tuples(st.sampled_from(["seed", "max_sim_s", "description", "bogus"]),
                                TOML_VALUES), max_size=3),
       sets=st.lists(st.tuples(st.sampled_from(KEYS + ["bus.nope", "acc.9.clock.ppm", "pc"]),
                               TOML_VALUES), max_size=3),
       raw=st.text(max_size=40))
def test_fuzzed_scenario_files(tmp_path, scenario, extra, sets, raw):
    """Scenario files with random keys, values, [set] entries and trailing junk."""
    lines = [f"scenario = {scenario}"]
    lines += [f"{k} = {v}" for k, v in dict(extra).items()]
    if sets:
        lines.append("[set]")
        lines += [f'"{k}" = {v}' for k, v in dict(sets).items()]
    text = "\n".join(lines) + "\n" + raw
    path = tmp_path / "s.toml"
    path.write_bytes(text.encode("utf-8", "replace"))
    # A valid file runs: keep it to a few simulated milliseconds.
    rc, _, err = run_cli("run", str(path), "--out", str(tmp_path / "o"), "--max-sim-s", "0.002")
    if rc == 1:  # the run itself: an emulator verdict or failure, reported in summary.json
        assert (tmp_path / "o" / "summary.json").is_file() and "Traceback" not in err
        return
    assert_clean(rc, err, "run")


SET_VALUES = st.one_of(
    st.text(max_size=12), st.integers().map(str), st.floats().map(repr),
    st.sampled_from(["", "inf", "-inf", "nan", "1e400", "9" * 400, "0x", "1_", "true", "none",
                     "[1,2", "1,2,3,4,5,6", "(0.1, 0.2)", "-0", "1e-400", "\x00", "🦴"]))


@given(key=st.sampled_from(KEYS), value=SET_VALUES)
def test_fuzzed_set_values(key, value):
    """Any value for any key: a tree that builds a system, or a UsageError naming the key."""
    with time_limit(30.0):
        try:
            cfg = apply_overrides(SystemConfig(), {key: value})
        except UsageError as exc:
            text = str(exc)
            # The key itself, or its section and field (the plant names a joint by name).
            leaf = key.rsplit(".", 1)[1]
            names = text.startswith(key) or (text.startswith(key.split(".")[0])
                                             and (leaf in text or leaf.isdigit()))
            assert names and "\n" not in text, text
            return
        build_system(cfg, seed=0)


def test_set_values_on_the_command_line(tmp_path):
    """The same through the CLI: exit 2 and one line."""
    for value in ("inf", "nan", "1e400", "[1,2", "🦴", ""):
        rc, _, err = run_cli("run", "move", "--out", str(Path(tmp_path) / "o"),
                             "--set", f"plant.gravity_mps2={value}")
        assert rc == 2 and "plant.gravity_mps2" in err and len(err.strip().splitlines()) == 1
