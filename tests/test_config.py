"""The configuration tree: --set addressing, type conversion and errors that name the key."""

import pytest

from emulator.clock import Oscillator
from emulator.config import SystemConfig
from harness.config import apply_overrides, flatten, parse_set
from harness.errors import UsageError


def test_override_nested_and_indexed():
    cfg = apply_overrides(SystemConfig(), {"bus.bitrate": "500000", "acc.1.clock.ppm": "-3.5",
                                           "pc.rt.latency_std_ns": "1e5",
                                           "pc.firmware.use_semaphore": "false"})
    assert cfg.bus.bitrate == 500_000
    assert cfg.acc[1].clock.ppm == -3.5
    assert cfg.acc[0].clock.ppm == SystemConfig().acc[0].clock.ppm
    assert cfg.pc.rt.latency_std_ns == 100_000
    assert cfg.pc.firmware.use_semaphore is False


@pytest.mark.parametrize("key,value,needle", [
    ("bus.bitrat", "1", "no key 'bitrat'"),
    ("bus.bitrate", "fast", "expected an integer"),
    ("bus.bitrate", "1.5", "expected an integer"),
    ("acc.7.clock.ppm", "1", "not an index"),
    ("pc.firmware.use_semaphore", "maybe", "true or false"),
    ("bus", "1", "is a section"),
    ("bus.bitrate.x", "1", "below a value"),
    ("acc.-1.clock.ppm", "5", "not an index"),
    ("acc.3.clock.ppm", "5", "not an index"),
])
def test_bad_overrides_name_the_key(key, value, needle):
    with pytest.raises(UsageError) as exc:
        apply_overrides(SystemConfig(), {key: value})
    assert key in str(exc.value) and needle in str(exc.value)


def test_parse_set_requires_equals():
    assert parse_set(["a.b=1"]) == {"a.b": "1"}
    with pytest.raises(UsageError, match="KEY=VALUE"):
        parse_set(["a.b"])


def test_validate_rejects_non_integer_bit_time():
    with pytest.raises(UsageError, match="bus.bitrate: 300000 does not give a whole number"):
        apply_overrides(SystemConfig(), {"bus.bitrate": "300000"})


def test_flatten_lists_every_leaf():
    flat = flatten(SystemConfig())
    assert flat["bus.bitrate"] == 1_000_000
    assert "acc.2.clock.phase_ns" in flat


def test_oscillator_ticks_from_count_not_accumulation():
    osc = Oscillator(period_ns=1_000_000, ppm=20.0, phase_ns=130_000)
    # Independent: a crystal 20 ppm fast runs at 1000.02 Hz; after one hour of ticks it is
    # 3_600_000 * 1 ms * 20e-6 / (1 + 20e-6) = 71.9986 ms ahead of nominal.
    n = 3_600_000
    ahead_ns = n * 1_000_000 - (osc.tick_time(n) - 130_000)
    assert abs(ahead_ns - 3.6e12 * 20e-6 / (1 + 20e-6)) <= 1
    assert abs(osc.local_time(osc.tick_time(n)) - n * 1_000_000) <= 1
    slow = Oscillator(period_ns=1_000_000, ppm=-20.0)
    assert slow.tick_time(n) > n * 1_000_000


@pytest.mark.parametrize("key,value", [
    ("pc.rt.latency_std_ns", "-1"), ("relay.open_delay_ns", "-5"), ("sp.adc.range_v", "0"),
    ("dpm.words", "4"), ("pc.rt.compute_ns", "20000000"), ("sp.adc.conversion_ns", "2000000"),
    ("acc.1.hw.dac_bits", "40"),
])
def test_validate_names_the_bad_key(key, value):
    """Each section validates itself; the error starts with the full dotted key."""
    with pytest.raises(UsageError) as exc:
        apply_overrides(SystemConfig(), {key: value})
    assert str(exc.value).startswith(f"{key}: ")


def test_coupled_keys_in_any_order():
    """A section sees all of its new values at once: raising the RT period and then the
    compute time is as valid as the other order."""
    for order in (("pc.clock.period_ns", "pc.rt.compute_ns"),
                  ("pc.rt.compute_ns", "pc.clock.period_ns")):
        values = {"pc.clock.period_ns": "40000000", "pc.rt.compute_ns": "30000000"}
        cfg = apply_overrides(SystemConfig(), {k: values[k] for k in order})
        assert cfg.pc.rt.compute_ns == 30_000_000 and cfg.pc.clock.period_ns == 40_000_000


def test_integers_are_exact():
    cfg = apply_overrides(SystemConfig(), {"bus.epoch_ns": "1767225600000000123",
                                           "bus.tx_queue_len": "0x20"})
    assert cfg.bus.epoch_ns == 1_767_225_600_000_000_123
    assert cfg.bus.tx_queue_len == 32
