"""List the built-in (and plug-in) scenarios, one line each."""

from __future__ import annotations

import argparse
import inspect

from harness.config import flatten
from harness.scenarios import DEFAULT_SCENARIO, all_scenarios, get

HELP = "list built-in scenarios with one line each"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--params", metavar="NAME", default=None,
                   help="list the parameters of scenario NAME (set with --set scenario.KEY=V)")


def main(args: argparse.Namespace) -> int:
    if args.params is not None:
        cls = get(args.params)
        print(f"{cls.name}: {cls.summary}")
        doc = inspect.getdoc(cls.Params) or ""
        for line in doc.splitlines():
            print(f"  {line}")
        items = flatten(cls.Params())
        if not items or items == {"": []}:
            print("  (no parameters)")
        for key, value in items.items():
            print(f"  scenario.{key} = {value!r}")
        return 0
    scen = all_scenarios()
    width = max(len(n) for n in scen)
    for name, cls in scen.items():
        mark = " (default)" if name == DEFAULT_SCENARIO else ""
        print(f"{name:<{width}}  {cls.summary}{mark}")
    return 0
