"""Hypothesis profiles: `ci` (default: bounded, derandomized, so CI is repeatable and quick)
and `long` (a deeper search, run by hand): `HYPOTHESIS_PROFILE=long python -m pytest ...`."""

import os

from hypothesis import HealthCheck, settings

settings.register_profile("ci", max_examples=40, deadline=None, derandomize=True,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("long", max_examples=2000, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


def pytest_collection_modifyitems(config, items) -> None:
    """End-to-end (`slow`) tests first: with `--dist worksteal` (pyproject addopts) an idle
    worker takes queued tests from the busy one, so `-n 2` does not end on one long test."""
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)
