"""Motor power relay: only permit AND the operator's button close it; dropping permit opens it."""

import simpy

from emulator.relay import MotorPowerRelay, RelayConfig

CFG = RelayConfig(close_delay_ns=15_000_000, open_delay_ns=8_000_000)


def make(cfg=CFG):
    env = simpy.Environment()
    rail = []
    events = []
    relay = MotorPowerRelay(env, cfg, lambda on: rail.append((env.now, on)),
                            lambda kind, d: events.append((env.now, kind)))
    return env, relay, rail, events


def test_button_without_permit_does_nothing():
    env, relay, rail, events = make()
    assert not relay.press_button()
    env.run(until=100_000_000)
    assert rail == [] and not relay.contacts_closed


def test_close_after_pickup_delay_and_open_after_dropout_delay():
    env, relay, rail, events = make()
    relay.set_permit(True)
    env.run(until=1_000_000)
    assert relay.press_button()
    env.run(until=50_000_000)
    assert rail == [(1_000_000 + 15_000_000, True)]
    relay.set_permit(False)
    env.run(until=100_000_000)
    assert rail[-1] == (50_000_000 + 8_000_000, False)
    assert [k for _, k in events].count("power_on") == 1
    assert [k for _, k in events].count("relay_open") == 1


def test_permit_dropped_during_pickup_never_closes():
    env, relay, rail, _ = make()
    relay.set_permit(True)
    relay.press_button()
    env.run(until=5_000_000)
    relay.set_permit(False)
    env.run(until=100_000_000)
    assert rail == []


def test_welded_contacts_keep_the_rail_live():
    env, relay, rail, events = make()
    relay.set_permit(True)
    relay.press_button()
    env.run(until=20_000_000)
    relay.weld()
    relay.set_permit(False)
    env.run(until=100_000_000)
    assert rail == [(15_000_000, True)]
    assert any(k == "relay_welded" for _, k in events)


def test_stop_button_opens():
    env, relay, rail, _ = make()
    relay.set_permit(True)
    relay.press_button()
    env.run(until=20_000_000)
    relay.press_stop()
    env.run(until=40_000_000)
    assert rail[-1] == (28_000_000, False)
