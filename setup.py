"""Build hook: the hot modules listed in pyproject.toml's `[tool.robodoc-emulator] compiled`
are compiled with mypyc when a wheel is built (`pip install .`).  An editable install
(`pip install -e .`) runs the sources as they are, so an edit always takes effect; the same
sources run either way (docs/performance.md, "The compiled build").

ROBODOC_EMU_COMPILE=0 builds a pure-Python wheel; =1 compiles an editable install too."""

from __future__ import annotations

import os
import sys
import tomllib
from pathlib import Path

from setuptools import setup


def _compile_wanted() -> bool:
    flag = os.environ.get("ROBODOC_EMU_COMPILE", "").strip()
    if flag not in ("", "0", "1"):
        sys.exit(f"ROBODOC_EMU_COMPILE={flag!r}: expected 0 or 1")
    if flag:
        return flag == "1"
    # Only the wheel build compiles; metadata and editable builds never run mypyc.
    return "bdist_wheel" in sys.argv


def _ext_modules() -> list:
    if not _compile_wanted():
        return []
    from mypyc.build import mypycify

    here = Path(__file__).parent
    table = tomllib.loads((here / "pyproject.toml").read_text())
    modules = table["tool"]["robodoc-emulator"]["compiled"]
    # One C file per module, so the C compiler can build them in parallel.
    return mypycify(modules, opt_level="3", multi_file=True)


setup(ext_modules=_ext_modules(),
      options={"build_ext": {"parallel": os.cpu_count() or 1}})
