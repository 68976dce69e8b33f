"""The command line: --help for every command, and bad input -> one line, exit code 2."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from harness.cli import COMMANDS, main


def run_cli(capsys, *argv: str) -> tuple[int, str, str]:
    try:
        rc = main(list(argv))
    except SystemExit as exc:  # argparse's own errors and --help
        rc = int(exc.code or 0)
    out = capsys.readouterr()
    return rc, out.out, out.err


@pytest.mark.parametrize("cmd", list(COMMANDS))
def test_help_for_every_command(capsys, cmd):
    rc, out, _ = run_cli(capsys, cmd, "--help")
    assert rc == 0 and "usage: robodoc-emu" in out


def test_scenarios_lists_move(capsys):
    rc, out, _ = run_cli(capsys, "scenarios")
    assert rc == 0
    assert any(line.startswith("move ") for line in out.splitlines())


@pytest.mark.parametrize("argv,needle", [
    (["run", "no-such-scenario"], "unknown scenario 'no-such-scenario'"),
    (["run", "move", "--set", "bus.bitrat=1"], "no key 'bitrat'"),
    (["run", "move", "--set", "bus.bitrate=fast"], "bus.bitrate"),
    (["run", "move", "--set", "bus.bitrate=300000"], "bus.bitrate"),
    (["run", "move", "--set", "novalue"], "KEY=VALUE"),
    (["run", "move", "--seed", "-3"], "--seed"),
    (["run", "move", "--fault", "encoder.redundant.stuck:axis=theta1"], "fault"),
    (["run", "move", "--trace-format", "xls"], "invalid choice"),
    (["bench", "--repeats", "0"], "--repeats"),
    (["dbc", "-o", "/nonexistent-dir/x.dbc"], "nonexistent-dir"),
    (["no-such-command"], "invalid choice"),
])
def test_bad_input_is_one_line_and_exit_2(capsys, tmp_path, argv, needle):
    rc, out, err = run_cli(capsys, *argv)
    assert rc == 2
    assert needle in err
    assert "Traceback" not in err + out
    # One error line (argparse adds its usage line before it).
    assert len([ln for ln in err.splitlines() if "error" in ln]) == 1


@pytest.mark.parametrize("text,needle", [
    ("scenario = 'move'\n[set\n", "not valid TOML"),
    ("scenario = 'move'\ncolour = 'red'\n", "unknown key 'colour'"),
    ("seed = 3\n", "'scenario'"),
    ("scenario = 'move'\nseed = -1\n", "'seed'"),
    ("scenario = 'move'\n[set]\n'pc.rt.latency_std_ns' = 'soon'\n", "pc.rt.latency_std_ns"),
    ("scenario = 'move'\n[set.bus]\nbitrat = 5\n", "bus.bitrat"),
])
def test_bad_scenario_file(capsys, tmp_path, text, needle):
    f = tmp_path / "s.toml"
    f.write_text(text)
    rc, out, err = run_cli(capsys, "run", str(f), "--out", str(tmp_path / "o"))
    assert rc == 2 and needle in err and "Traceback" not in err


def test_missing_scenario_file(capsys, tmp_path):
    rc, _, err = run_cli(capsys, "run", str(tmp_path / "missing.toml"))
    assert rc == 2 and "no such scenario file" in err


def test_console_entry_point_runs_as_module():
    proc = subprocess.run([sys.executable, "-m", "harness", "scenarios"], capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 0 and "move" in proc.stdout


def test_bad_kernel_setting_is_one_line_and_exit_2(monkeypatch, capsys):
    """ROBODOC_EMU_KERNEL naming no kernel: one line naming the variable and the value, exit
    2, no traceback; in a fresh interpreter too, where the plant would compile its step at
    import."""
    monkeypatch.setenv("ROBODOC_EMU_KERNEL", "fortran")
    rc, out, err = run_cli(capsys, "scenarios")
    assert rc == 2 and out == ""
    assert err == "robodoc-emu: error: ROBODOC_EMU_KERNEL='fortran' is not one of auto, numba, " \
                  "python\n"
    proc = subprocess.run([sys.executable, "-m", "harness", "run", "move", "--max-sim-s", "1"],
                          capture_output=True, text=True, timeout=60,
                          env={**os.environ, "ROBODOC_EMU_KERNEL": "fortran"})
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.splitlines() == [err.rstrip("\n")]
