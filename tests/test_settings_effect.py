"""No setting accepted and ignored: every key of the configuration tree, set to another valid
value, reaches the object of the assembled system that uses it, or is refused with the reason.

The walk covers `flatten(SystemConfig())`, so a key added to the tree without a consumer
listed here fails this test until its consumer is named below.
"""

from __future__ import annotations

import contextlib
import io
import re
from typing import Any

import pytest

from emulator.config import SystemConfig
from emulator.system import System, build_system
from harness.cli import main
from harness.config import apply_overrides, flatten
from harness.errors import UsageError
from harness.scenarios.mill import plan as mill_plan

DEFAULT = SystemConfig()
FLAT = flatten(DEFAULT)

# Changed values where "a bit different" is not valid or not different enough.
SPECIAL: dict[str, Any] = {
    "bus.bitrate": 500_000,
    "bus.name": "vcan1",
    "plant.initial_tool": "cutter",
    "plant.tools.0.name": "probe_b",  # with initial_tool, below
    "sp.adc.bits": 14,
    "acc.0.hw.dac_bits": 14, "acc.1.hw.dac_bits": 12, "acc.2.hw.dac_bits": 15,
    "pc.firmware.kin.elbow": -1,
    "plant.max_step_s": 2.5e-4,
    "plant.contact.newton_iterations": 6,
    "plant.tools.1.name": "burr",
    "pc.rt.latency_model": "uniform",
    "traffic.ids": [0x7F0],
    "traffic.period_ns": [1_000_000],
    "traffic.dlc": [8],
}
# Keys that need a companion setting to stay valid.
COMPANION: dict[str, dict[str, Any]] = {
    "plant.tools.0.name": {"plant.initial_tool": "probe_b"},
    # one extra-traffic source needs its identifier, period and payload size together
    "traffic.ids": {"traffic.period_ns": "1000000", "traffic.dlc": "8"},
    "traffic.period_ns": {"traffic.ids": "0x7F0", "traffic.dlc": "8"},
    "traffic.dlc": {"traffic.ids": "0x7F0", "traffic.period_ns": "1000000"},
    "traffic.jitter_ns": {"traffic.ids": "0x7F0", "traffic.period_ns": "1000000",
                          "traffic.dlc": "8"},
}


def _changed(key: str, value: Any) -> Any:
    """A valid value different from `value` (the default of `key`)."""
    if key in SPECIAL:
        return SPECIAL[key]
    if isinstance(value, bool):
        return not value
    if isinstance(value, int):
        return value + 1 if value >= 0 else value - 1
    if isinstance(value, float):
        return value * 0.9 if value else 0.001
    if isinstance(value, list):
        out = list(value)
        out[0] = _changed(f"{key}[0]", out[0])
        return out
    if isinstance(value, tuple):
        return tuple(_changed(key, v) for v in value)
    raise AssertionError(f"{key}: add a changed value for {value!r} to SPECIAL")


def _as_text(value: Any) -> str:
    """The `--set` spelling of a value."""
    if isinstance(value, list):
        if value and isinstance(value[0], tuple):
            raise TypeError
        return ",".join(repr(v) for v in value)
    return str(value).lower() if isinstance(value, bool) else str(value)


def _channel(system: System, axis: str) -> Any:
    for acc in system.accs:
        for ch in acc.firmware.cfg.channels:
            if ch.name == axis:
                return ch
    raise AssertionError(axis)


# Tree prefix -> (object of the assembled system that holds that section's values, or a
# function of (system, rest of the key, new value) that checks the value is used).
def _consumers(system: System) -> dict[str, Any]:
    out: dict[str, Any] = {
        "pc.clock": system.pc.clock, "pc.rt": system.pc.rt,
        "pc.firmware": system.pc.firmware.cfg,
        "sp.clock": system.sp.clock, "sp.adc": system.sp.adc,
        "sp.firmware": system.sp.firmware.cfg,
        "dpm": system.dpm.cfg,
        "relay": system.relay.cfg, "plant": system.plant.cfg,
        # The mill verb's settings reach the firmware as the mill scenario's plan.
        "mill": mill_plan(system.cfg)[2],
    }
    for i, acc in enumerate(system.accs):
        out[f"acc.{i}.clock"] = acc.clock
        out[f"acc.{i}.hw"] = acc.hw
    return out


def _check_special(system: System, key: str, value: Any) -> bool:
    """Keys consumed at construction rather than held: check their effect."""
    bus = system.bus
    if key == "bus.bitrate":
        assert bus.bit_ns == 1_000_000_000 // value
    elif key == "bus.epoch_ns":
        assert bus.epoch_ns == value
    elif key == "bus.name":
        assert bus.name == value
    elif key == "bus.tx_queue_len":
        assert {c.tx_queue_len for c in bus.controllers} == {value}
    elif key == "dpm.sp_access_ns":
        assert system.sp.dpm.access_ns == value
    elif key == "dpm.pc_access_ns":
        assert system.pc.dpm.access_ns == value
    elif key.startswith("mill."):
        from harness.scenarios.mill import plan

        _, _, settings = plan(system.cfg)  # what the mill scenario commands
        assert _normal(getattr(settings, key.split(".")[1])) == _normal(value)
    elif key.startswith("traffic."):
        (node,) = system.traffic
        leaf = {"ids": "can_id", "period_ns": "period_ns", "dlc": "dlc",
                "jitter_ns": "jitter_ns"}[key.split(".")[1]]
        assert getattr(node, leaf) == (value[0] if isinstance(value, list) else value)
    elif key.startswith("servo."):
        _, axis, leaf = key.split(".")
        assert getattr(_channel(system, axis), leaf) == value
    elif key == "probes.truth_every_ticks":
        ticks = []
        system.accs[0].tick_hooks.append(lambda: ticks.append(1))  # counted independently
        system.run(100_000_000)
        n = len(system.probes.series("truth.q0")[0])
        assert len(ticks) > 50 and n == len(ticks) // value, (n, len(ticks), value)
    else:
        return False
    return True


def _under(key: str, pattern: str) -> bool:
    """`key` is the refused `pattern` or below it (`*`: any index)."""
    rx = re.escape(pattern).replace(r"\*", r"\d+")
    return re.fullmatch(rx + r"(\..*)?", key) is not None


def _lookup(obj: Any, rest: list[str]) -> Any:
    for part in rest:
        obj = obj[int(part)] if isinstance(obj, tuple) else getattr(obj, part)
    return obj


def _normal(v: Any) -> Any:
    if isinstance(v, (tuple, list)):
        return [_normal(x) for x in v]
    return v


@pytest.mark.parametrize("key", sorted(FLAT))
def test_every_key_takes_effect_or_is_refused(key):
    """Set the key to another valid value: refused with a reason, or used by the system."""
    default = FLAT[key]
    refused = [k for k in SystemConfig.UNSETTABLE if _under(key, k)]
    value = "x" if refused and isinstance(default, str) else _changed(key, default)
    try:
        text = _as_text(value)
    except TypeError:  # a tuple of pairs: no --set spelling; TOML gives the list itself
        text = value
    overrides = {key: text, **COMPANION.get(key, {})}
    if refused:
        with pytest.raises(UsageError) as exc:
            apply_overrides(DEFAULT, overrides)
        assert str(exc.value).startswith(f"{key}: cannot be set: ")
        return
    cfg = apply_overrides(DEFAULT, overrides)
    assert _normal(flatten(cfg)[key]) == _normal(value)
    system = build_system(cfg, seed=0)
    if _check_special(system, key, value):
        return
    consumers = _consumers(system)
    prefix = max((p for p in consumers if key == p or key.startswith(p + ".")), key=len,
                 default=None)
    assert prefix is not None, f"{key}: no consumer known; name the object that uses it"
    held = _lookup(consumers[prefix], key[len(prefix) + 1:].split(".") if key != prefix else [])
    assert _normal(held) == _normal(value), f"{key}: set {value!r}, the system uses {held!r}"


def test_unsettable_keys_exist_and_hold_the_derived_values():
    """Each refused key names a leaf or section of the tree, and the tree shows what the
    firmware runs with: the converter's bits, the RT timer's period, the drawing's links."""
    for key in SystemConfig.UNSETTABLE:
        assert any(_under(k, key) for k in FLAT), key
    cfg = apply_overrides(DEFAULT, {"sp.adc.bits": "16", "pc.clock.period_ns": "20000000",
                                    "plant.geometry.l1_m": "0.5"})
    assert cfg.sp.firmware.ad_bits == 16
    assert cfg.pc.firmware.period_ns == 20_000_000
    assert cfg.pc.firmware.kin.l1_m == 0.5
    system = build_system(cfg, seed=0)
    assert system.sp.firmware.cfg.ad_bits == 16
    assert system.pc.firmware.cfg.kin.l1_m == 0.5
    assert system.pc.firmware.dt_s == pytest.approx(0.020)


def test_refusal_names_the_source_key_on_the_command_line(tmp_path):
    """`--set pc.firmware.kin.l1_m=0.5` exits 2 with one line naming what to set instead."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        rc = main(["run", "move", "--out", str(tmp_path), "--set", "pc.firmware.kin.l1_m=0.5"])
    assert rc == 2
    lines = err.getvalue().strip().splitlines()
    assert len(lines) == 1 and "pc.firmware.kin.l1_m" in lines[0]
    assert "plant.geometry.l1_m" in lines[0]

