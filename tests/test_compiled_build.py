"""The compiled build behaves as the sources do.

`pip install .` compiles the modules listed in pyproject.toml (`[tool.robodoc-emulator]
compiled`) with mypyc; the test suite runs the sources (editable install).  This test builds
the compiled modules into a copy of the tree, checks that the copy really imports them as
extension modules, and compares a run's trace and time series byte for byte with the same
run on the sources, at a seed no other test uses (the copy runs the mypyc-compiled joint step,
the sources numba's compilation of the same function)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("emulator", "firmware", "plant", "harness")


def _compiled_modules() -> list[str]:
    table = tomllib.loads((ROOT / "pyproject.toml").read_text())
    return table["tool"]["robodoc-emulator"]["compiled"]


def test_every_compiled_module_exists_and_is_type_checked_in_ci() -> None:
    table = tomllib.loads((ROOT / "pyproject.toml").read_text())
    checked = set(table["tool"]["mypy"]["files"])
    for path in _compiled_modules():
        assert (ROOT / path).is_file(), path
        assert path in checked, f"{path} is compiled but not in [tool.mypy] files"


def _run(cwd: Path, out: Path, env: dict[str, str]) -> None:
    cmd = [sys.executable, "-m", "harness", "run", "move", "--seed", "7", "--out", str(out)]
    subprocess.run(cmd, cwd=cwd, env=env, check=True, capture_output=True, timeout=600)


@pytest.mark.slow
def test_the_compiled_build_writes_the_same_trace_bytes(tmp_path: Path) -> None:
    tree = tmp_path / "tree"
    tree.mkdir()
    for pkg in PACKAGES:
        shutil.copytree(ROOT / pkg, tree / pkg,
                        ignore=shutil.ignore_patterns("__pycache__", "*.so"))
    for name in ("setup.py", "pyproject.toml"):
        shutil.copy(ROOT / name, tree / name)
    env = {**os.environ, "ROBODOC_EMU_COMPILE": "1", "PYTHONPATH": str(tree),
           "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    build = subprocess.run(
        [sys.executable, "setup.py", "-q", "build_ext", "--inplace",
         "--build-temp", str(tmp_path / "build")],
        cwd=tree, env=env, capture_output=True, text=True, timeout=900)
    assert build.returncode == 0, build.stderr[-3000:]

    names = [p.removesuffix(".py").replace("/", ".") for p in _compiled_modules()]
    probe = ("import importlib, sys\n"
             "from harness.bench import compiled_modules\n"
             "for m in sys.argv[1:]:\n"
             "    print(importlib.import_module(m).__file__)\n"
             "from plant import joint_step\n"
             "print(joint_step.KERNEL, 'numba' in sys.modules)\n"
             "print(','.join(compiled_modules()))\n")
    lines = subprocess.run([sys.executable, "-c", probe, *names], cwd=tree, env=env,
                           check=True, capture_output=True, text=True).stdout.split("\n")
    for name, f in zip(names, lines[:len(names)], strict=True):
        assert f.endswith(".so") and f.startswith(str(tree)), (name, f)
    # the mypyc-compiled joint step runs, and numba is not even imported
    assert lines[len(names)] == "mypyc False"
    assert lines[len(names) + 1].split(",") == sorted(names)  # what `bench` reports

    _run(tree, tmp_path / "compiled", env)
    plain_env = {**os.environ, "PYTHONPATH": str(ROOT),
                 "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    _run(ROOT, tmp_path / "plain", plain_env)
    for name in ("trace.log", "timeseries.csv"):
        a = (tmp_path / "compiled" / name).read_bytes()
        b = (tmp_path / "plain" / name).read_bytes()
        assert len(a) > 1000, name
        assert a == b, f"{name}: the compiled build differs from the sources"
