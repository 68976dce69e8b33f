"""The bitrate rule has one source: the bus and the configuration accept the same rates."""

from __future__ import annotations

import pytest
import simpy

from emulator.can import CanBus
from emulator.config import SystemConfig
from harness.config import apply_overrides
from harness.errors import UsageError

RATES = (1, 5_000, 9_999, 10_000, 20_000, 33_333, 50_000, 125_000, 300_000, 333_333, 500_000,
         800_000, 1_000_000, 2_000_000, 8_000_000)


@pytest.mark.parametrize("rate", RATES)
def test_bus_and_config_agree(rate: int) -> None:
    ok = 10_000 <= rate <= 1_000_000 and 1_000_000_000 % rate == 0  # classic CAN, whole ns
    try:
        CanBus(simpy.Environment(), bitrate=rate)
        bus_ok = True
    except ValueError:
        bus_ok = False
    try:  # the bus section validates itself; the walker names the key
        apply_overrides(SystemConfig(), {"bus.bitrate": str(rate)})
        cfg_ok = True
    except UsageError as exc:
        assert str(exc).startswith("bus.bitrate")
        cfg_ok = False
    assert bus_ok == cfg_ok == ok
