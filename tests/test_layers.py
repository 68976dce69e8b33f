"""The layering table of docs/architecture.md, checked on every import statement (ast).

| package | may import (besides the stdlib) |
| `plant/` | numpy, scipy, `plant` |
| `firmware/` | numpy, `firmware` |
| `emulator/` | simpy, can (python-can), numpy, `plant`, `firmware`, `emulator` |
| `harness/` | everything |

The table in the docs is parsed too, so the test and the page cannot drift apart.
"""

from __future__ import annotations

import ast
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ALLOWED = {
    "plant": {"numpy", "scipy", "numba", "plant"},
    "firmware": {"numpy", "firmware"},
    "emulator": {"simpy", "can", "numpy", "plant", "firmware", "emulator"},
}


def imports(path: Path, pkg: str) -> list[tuple[int, str]]:
    """(line, top-level package) of every import in a module of `pkg`, relative ones
    resolved, including imports inside functions and `if TYPE_CHECKING:` blocks."""
    tree = ast.parse(path.read_text(), str(path))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name.split(".")[0]) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            top = pkg if node.level else (node.module or "").split(".")[0]
            out.append((node.lineno, top))
    return out


def violations(pkg: str, paths: list[Path]) -> list[str]:
    bad = []
    for path in paths:
        for line, top in imports(path, pkg):
            if top in sys.stdlib_module_names or top == "__future__":
                continue
            if top not in ALLOWED[pkg]:
                bad.append(f"{path.name}:{line} imports {top}")
    return bad


@pytest.mark.parametrize("pkg", sorted(ALLOWED))
def test_layer_imports_only_what_the_table_allows(pkg):
    paths = sorted((ROOT / pkg).rglob("*.py"))
    assert len(paths) > 3
    bad = violations(pkg, paths)
    assert not bad, "\n".join(bad)


def test_table_in_the_docs_matches():
    """docs/architecture.md's table says the same as ALLOWED."""
    text = (ROOT / "docs" / "architecture.md").read_text()
    for pkg, allowed in ALLOWED.items():
        row = re.search(rf"^\| `{pkg}/` \|[^|]*\| (.*) \|$", text, re.M)
        assert row, pkg
        named = set(re.findall(r"`?([a-z_]+)(?:\.\*)?`?", row.group(1))) - {"stdlib"}
        assert named == allowed, (pkg, named)


def test_checker_sees_a_violation(tmp_path):
    """The checker itself: a firmware module importing simpy (even inside a function) and a
    plant module importing the emulator are reported; relative imports stay in the package."""
    fw = tmp_path / "probe.py"
    fw.write_text("from . import hal\nimport numpy as np\ndef f():\n    import simpy\n")
    assert violations("firmware", [fw]) == ["probe.py:4 imports simpy"]
    pl = tmp_path / "plant_probe.py"
    pl.write_text("from emulator.clock import ns\nimport math\n")
    assert violations("plant", [pl]) == ["plant_probe.py:1 imports emulator"]


def test_axis_orders_of_plant_and_firmware_agree():
    """Both layers write q = (theta1, theta2, z, roll, pitch) (docs/architecture.md); each
    keeps its own copy because neither may import the other."""
    from firmware.canmatrix import AXES
    from plant.config import JOINT_NAMES, PlantConfig

    assert JOINT_NAMES == AXES == ("theta1", "theta2", "z", "roll", "pitch")
    assert tuple(j.name for j in PlantConfig().joints) == JOINT_NAMES
