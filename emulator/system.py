"""System assembly: boards, bus, dual-port memory, relay and plant wired from one configuration.

Every random stream is spawned from the run's seed in a fixed order, so the same configuration
and seed give the same event schedule and the same trace bytes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import simpy

from emulator.boards.acc import AccBoard
from emulator.boards.base import PlantClock
from emulator.boards.pc import PcBoard
from emulator.boards.safety import SafetyBoard
from emulator.can.bus import CanBus
from emulator.config import ACC_NODES, AXIS_INDEX, SystemConfig
from emulator.dpm import DualPortMemory
from emulator.probes import EventLog, ProbeRecorder
from emulator.relay import MotorPowerRelay
from emulator.traffic import TrafficNode, attach_traffic
from firmware import canmatrix as cm
from firmware.acc import AccFirmware
from firmware.pc import PcFirmware
from firmware.safety import SafetyFirmware
from plant import Plant

# Order in which the run's seed is split; append only, so old seeds keep their streams.
STREAMS = ("plant", "pc_rt", "faults", "scenario", "pc_compute", "traffic")


@dataclass
class System:
    """A built system.  Attributes are the hardware; `run` advances simulated time."""

    cfg: SystemConfig
    env: simpy.Environment
    bus: CanBus
    plant: Plant
    plant_clock: PlantClock
    dpm: DualPortMemory
    relay: MotorPowerRelay
    pc: PcBoard
    accs: tuple[AccBoard, AccBoard, AccBoard]
    sp: SafetyBoard
    events: EventLog
    probes: ProbeRecorder
    rngs: dict[str, np.random.Generator]
    traffic: tuple[TrafficNode, ...] = ()

    def run(self, until_ns: int) -> None:
        """Advance simulated time to `until_ns`."""
        self.env.run(until=until_ns)

    def truth(self):
        """The plant's ground truth now (oracles and probes only)."""
        return self.plant_clock.sync().truth()


# -- assembly -------------------------------------------------------------------------------
def build_system(cfg: SystemConfig, seed: int) -> System:
    """Wire a system from `cfg`; randomness from `seed` only."""
    seq = np.random.SeedSequence(seed)
    children = seq.spawn(len(STREAMS))
    rngs = {name: np.random.default_rng(s) for name, s in zip(STREAMS, children, strict=True)}
    env = simpy.Environment()
    events = EventLog()
    probes = ProbeRecorder()
    bus = CanBus(env, bitrate=cfg.bus.bitrate, epoch_ns=cfg.bus.epoch_ns, name=cfg.bus.name)
    plant = Plant(cfg.plant, rngs["plant"])
    pclock = PlantClock(env, plant)
    dpm = DualPortMemory(cfg.dpm, lambda: env._now)  # the property would cost a call

    def rail(on: bool) -> None:
        pclock.sync().set_power(on)

    relay = MotorPowerRelay(env, cfg.relay, rail,
                            lambda kind, d: events.add(env.now, "relay", kind, d))
    common = dict(bus=bus, events=events, probes=probes, tx_queue_len=cfg.bus.tx_queue_len)
    pc = PcBoard(env, "PC", cfg.pc.clock, dpm=dpm.port("PC", cfg.dpm.pc_access_ns),
                 rt=cfg.pc.rt, rng=rngs["pc_rt"], compute_rng=rngs["pc_compute"],
                 **common)
    accs = tuple(
        AccBoard(env, cm.NODE_NAMES[node], cfg.acc[i].clock, plant=pclock,
                 axes=tuple(AXIS_INDEX[a] for a, _ in cm.ACC_CHANNELS[node]),
                 hw=cfg.acc[i].hw, **common)
        for i, node in enumerate(ACC_NODES))
    sp = SafetyBoard(env, "SP", cfg.sp.clock, plant=pclock, adc=cfg.sp.adc,
                     dpm=dpm.port("SP", cfg.dpm.sp_access_ns), relay=relay, **common)
    # Extra traffic attaches after the robot's nodes: their controllers keep their indices.
    traffic = attach_traffic(env, bus, cfg.traffic, rngs["traffic"])
    system = System(cfg, env, bus, plant, pclock, dpm, relay, pc, accs, sp, events, probes,
                    rngs, traffic)

    # The tree already holds the firmware's derived numbers (SystemConfig.UNSETTABLE).
    pc.start(PcFirmware(cfg.pc.firmware, pc))
    for i, acc in enumerate(accs):
        acc.start(AccFirmware(cfg.acc_firmware(i), acc))
    sp.start(SafetyFirmware(cfg.sp.firmware, sp))
    _install_truth_probe(system)
    return system


def _install_truth_probe(system: System) -> None:
    """Sample the plant's ground truth at ACC1's servo ticks (no extra events, no extra
    plant steps: the plant is already at that instant for the servo)."""
    every = system.cfg.probes.truth_every_ticks
    probes = system.probes
    env = system.env
    count = 0

    names = ("truth.tip_x_m", "truth.tip_y_m", "truth.tip_z_m", "truth.yaw_rad",
             "truth.pitch_rad", "truth.force_n", "truth.q0", "truth.q1", "truth.q2",
             "truth.q3", "truth.q4", "truth.power")
    plant = system.plant_clock
    chans: list = []  # (times.append, values.append) per name, from the first sample on

    def sample() -> None:
        nonlocal count
        count += 1
        if count % every:
            return
        if not chans:
            for name in names:
                ts, vs = probes.channel(name)
                chans.append((ts.append, vs.append))
        t = env._now
        for (t_append, v_append), value in zip(chans, plant.sync().probe(), strict=True):
            t_append(t)
            v_append(float(value))

    system.accs[0].tick_hooks.append(sample)
