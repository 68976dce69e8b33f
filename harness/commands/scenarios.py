"""List the built-in (and plug-in) scenarios, one line each."""

from __future__ import annotations

import argparse

from harness.scenarios import DEFAULT_SCENARIO, all_scenarios

HELP = "list built-in scenarios with one line each"


def add_arguments(p: argparse.ArgumentParser) -> None:
    pass


def main(args: argparse.Namespace) -> int:
    scen = all_scenarios()
    width = max(len(n) for n in scen)
    for name, cls in scen.items():
        mark = " (default)" if name == DEFAULT_SCENARIO else ""
        print(f"{name:<{width}}  {cls.summary}{mark}")
    return 0
