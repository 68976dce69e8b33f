"""CI proves the README: .ci/run runs exactly the README's test command."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _commands(text: str) -> list[str]:
    return [ln.strip() for ln in text.splitlines() if ln.startswith("    python -m pip install")]


def test_ci_runs_the_readme_test_command():
    readme = _commands((ROOT / "README.md").read_text())
    assert len(readme) == 2, readme  # install-and-run, install-and-test
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert readme[1] in [ln.strip() for ln in ci]
    assert "robodoc-emu run" in readme[0]


def test_readme_lists_every_command():
    from harness.cli import COMMANDS

    text = (ROOT / "README.md").read_text()
    for name in COMMANDS:
        assert f"`robodoc-emu {name}" in text, name
