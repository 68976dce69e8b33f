"""Command-line policies: every command module is listed and a listed one that is missing
fails loudly; a reader that closes the pipe ends a command quietly with exit 0."""

from __future__ import annotations

import pkgutil
import subprocess
import sys
from pathlib import Path

import pytest

import harness.commands
from harness import cli

ROOT = Path(__file__).resolve().parents[1]


def test_every_command_module_is_listed():
    """A module in harness/commands that COMMANDS does not name would never be reachable."""
    found = pkgutil.iter_modules(harness.commands.__path__)
    modules = {f"harness.commands.{m.name}" for m in found}
    assert modules == set(cli.COMMANDS.values())


def test_missing_command_module_fails_loudly(monkeypatch):
    """A listed command without its module is an error naming the module, not a command
    silently missing from --help."""
    monkeypatch.setitem(cli.COMMANDS, "ghost", "harness.commands.ghost")
    with pytest.raises(ModuleNotFoundError, match="harness.commands.ghost"):
        cli.build_parser()


def test_broken_pipe_exits_quietly(tmp_path):
    """`robodoc-emu trace big.log | head -1`: exit 0, nothing on stderr."""
    path = tmp_path / "big.log"
    path.write_text("".join(f"({1767225600 + i // 1000}.{i % 1000:03d}000) can0 181#0102 R\n"
                            for i in range(200_000)))
    proc = subprocess.Popen([sys.executable, "-m", "harness", "trace", str(path)], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert proc.stdout is not None and proc.stderr is not None
    first = proc.stdout.readline()
    proc.stdout.close()  # the reader leaves
    err = proc.stderr.read()
    rc = proc.wait(timeout=120)
    assert first.startswith(b"(1767225600.000000) can0 181#0102")
    assert rc == 0 and err == b"", err.decode()
