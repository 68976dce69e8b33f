"""Scenario parameters: `--set scenario.KEY=VALUE`, validation, and `scenarios --params`."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from harness.errors import UsageError
from harness.plan import from_dict
from harness.run import RunSpec, configure


def test_scenario_settings_reach_the_scenario() -> None:
    scen, cfg = configure(RunSpec("obstacle", overrides=(("scenario.recovery", "3"),
                                                         ("scenario.rigid", "true"),
                                                         ("bus.bitrate", "500000"))))
    assert scen.params.recovery == 3 and scen.params.rigid is True
    assert cfg.bus.bitrate == 500000
    assert cfg.probes.truth_every_ticks == 1  # the scenario's own configuration


@pytest.mark.parametrize(("key", "value", "message"), [
    ("scenario.recovery", "4", "scenario.recovery must be one of 1, 2, 3"),
    ("scenario.rigid", "maybe", "scenario.rigid: expected true or false"),
    ("scenario.nope", "1", "scenario.nope: no key 'nope' in scenario"),
])
def test_bad_scenario_settings_name_the_key(key: str, value: str, message: str) -> None:
    with pytest.raises(UsageError, match=message.replace(".", r"\.")):
        configure(RunSpec("obstacle", overrides=((key, value),)))


def test_a_scenario_without_settings_rejects_any() -> None:
    with pytest.raises(UsageError, match="scenario.x"):
        configure(RunSpec("move", overrides=(("scenario.x", "1"),)))


def test_scenario_parameter_is_set_and_converted() -> None:
    scen, _ = configure(RunSpec("point-of-contact", 0, (("scenario.readings", "7"),
                                                        ("scenario.side_azimuth_deg", "45"))))
    assert scen.params.readings == 7 and scen.params.side_azimuth_deg == 45.0


@pytest.mark.parametrize("key,value,word", [
    ("scenario.nope", "1", "nope"),
    ("scenario.readings", "2", "readings"),
    ("scenario.confirm", "maybe", "confirm"),
])
def test_bad_scenario_parameter_names_the_key(key: str, value: str, word: str) -> None:
    name = "pin-registration" if "confirm" in key else "point-of-contact"
    with pytest.raises(UsageError, match=word):
        configure(RunSpec(name, 0, ((key, value),)))


def test_cli_lists_parameters_and_rejects_a_bad_one_with_exit_2(tmp_path) -> None:
    out = subprocess.run([sys.executable, "-m", "harness", "scenarios", "--params",
                          "calibration"], capture_output=True, text=True, check=True).stdout
    assert "scenario.orientations" in out and "scenario.clearance_m" in out
    bad = subprocess.run([sys.executable, "-m", "harness", "run", "guide", "--out",
                          str(tmp_path), "--set", "scenario.gain=1"], capture_output=True,
                         text=True)
    assert bad.returncode == 2 and "gain" in bad.stderr and "Traceback" not in bad.stderr


def test_plan_validation_names_the_key() -> None:
    ok = {"pins_ct_m": [[0, 0, 0], [0.05, 0, 0], [0, 0.05, 0]]}
    assert len(from_dict(ok).pins_ct_m) == 3
    with pytest.raises(UsageError, match="pins_ct_m"):
        from_dict({"pins_ct_m": [[0, 0, 0], [0.05, 0, 0], [0.1, 0, 0]]})  # collinear
    with pytest.raises(UsageError, match="cavity"):
        from_dict({**ok, "cavity_ct_m": [[0, 0]]})
    with pytest.raises(UsageError, match="surprise"):
        from_dict({**ok, "surprise": 1})
    assert json.loads(from_dict(ok).to_json())["format"] == "robodoc-plan/1"


def test_a_variable_length_scenario_list_takes_another_length() -> None:
    """A list of poses has no fixed length (a per-axis list does: test_config)."""
    scen, _ = configure(RunSpec("calibration", 0, (("scenario.orientations",
                                                    "0,0,2.2,0.4,-2.2,0.4"),)))
    assert scen.params.orientations == (0.0, 0.0, 2.2, 0.4, -2.2, 0.4)
