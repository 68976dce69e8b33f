"""`--set scenario.KEY=VALUE`: a scenario's own settings, validated like the configuration."""

from __future__ import annotations

import pytest

from harness.errors import UsageError
from harness.run import RunSpec, configure


def test_scenario_settings_reach_the_scenario() -> None:
    scen, cfg = configure(RunSpec("obstacle", overrides=(("scenario.recovery", "3"),
                                                         ("scenario.rigid", "true"),
                                                         ("bus.bitrate", "500000"))))
    assert scen.params.recovery == 3 and scen.params.rigid is True
    assert cfg.bus.bitrate == 500000
    assert cfg.probes.truth_every_ticks == 1  # the scenario's own configuration


@pytest.mark.parametrize(("key", "value", "message"), [
    ("scenario.recovery", "4", "scenario.recovery: recovery must be one of 1, 2, 3"),
    ("scenario.rigid", "maybe", "scenario.rigid: expected true or false"),
    ("scenario.nope", "1", "scenario.nope: no key 'nope' in scenario"),
])
def test_bad_scenario_settings_name_the_key(key: str, value: str, message: str) -> None:
    with pytest.raises(UsageError, match=message.replace(".", r"\.")):
        configure(RunSpec("obstacle", overrides=((key, value),)))


def test_a_scenario_without_settings_rejects_any() -> None:
    with pytest.raises(UsageError, match="scenario.x"):
        configure(RunSpec("move", overrides=(("scenario.x", "1"),)))
