"""Extra CAN traffic: other nodes on the bus (a display, a data logger, a second robot's
controllers) sending periodic frames at given identifiers, rates and payload sizes.

Each source is a node of its own with a real controller (`CanBus.attach`): its frames
arbitrate against the robot's and occupy the bus for their bit time, and they appear in the
trace like any other frame.  Bus load is therefore a parameter: a source of period P and
payload n bytes adds about (47 + 8 n + stuff bits) / (bitrate P) of load.

May touch: the bus (through its controllers) and the generator it is handed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import simpy

from emulator.can.bus import CanBus
from emulator.can.frame import Frame
from emulator.sched import call_later
from firmware import canmatrix as cm


@dataclass(frozen=True)
class TrafficConfig:
    """Extra traffic sources, one per entry of `ids` (11-bit identifiers, none of the robot's
    CAN matrix); `period_ns[i]` the period and `dlc[i]` the payload bytes of source i.  Each
    source starts at a random phase within its first period and its payload bytes are random
    (both from the run's seed).  `jitter_ns`: each frame is queued up to this much late
    (uniform), as a node's own software timer would."""

    ids: tuple[int, ...] = ()
    period_ns: tuple[int, ...] = ()
    dlc: tuple[int, ...] = ()
    jitter_ns: int = 0

    def __post_init__(self) -> None:
        if not len(self.ids) == len(self.period_ns) == len(self.dlc):
            raise ValueError(f"ids, period_ns and dlc: need one value per source each, got "
                             f"{len(self.ids)}, {len(self.period_ns)} and {len(self.dlc)}")
        for i, (can_id, period, dlc) in enumerate(zip(self.ids, self.period_ns, self.dlc,
                                                       strict=True)):
            if not 0 <= can_id <= 0x7FF:
                raise ValueError(f"ids.{i}: {can_id:#x} is not an 11-bit identifier")
            if can_id in cm.BY_ID or can_id == cm.NMT_ID:
                raise ValueError(f"ids.{i}: {can_id:#x} is the robot's {cm.BY_ID[can_id].name}"
                                 if can_id in cm.BY_ID else f"ids.{i}: 0x0 is NMT")
            if period < 100_000:
                raise ValueError(f"period_ns.{i}: must be >= 100000 (0.1 ms), got {period}")
            if not 0 <= dlc <= 8:
                raise ValueError(f"dlc.{i}: must be 0..8, got {dlc}")
        if len(set(self.ids)) != len(self.ids):
            raise ValueError("ids: two sources with the same identifier would collide")
        if self.jitter_ns < 0:
            raise ValueError(f"jitter_ns: must be >= 0, got {self.jitter_ns}")


class TrafficNode:
    """One extra node: sends its frame every period through its own controller."""

    def __init__(self, env: simpy.Environment, bus: CanBus, name: str, can_id: int,
                 period_ns: int, dlc: int, jitter_ns: int, rng: np.random.Generator) -> None:
        self.env = env
        self.ctrl = bus.attach(name)  # receives nothing it acts on
        self.can_id = can_id
        self.period_ns = period_ns
        self.dlc = dlc
        self.jitter_ns = jitter_ns
        self._rng = rng
        self.sent = 0
        self.dropped = 0  # TX queue full: the node's driver would report a write error
        self._n = 0
        self._phase = int(rng.integers(0, period_ns))
        self._arm()

    def _arm(self) -> None:
        t = self._phase + self._n * self.period_ns
        if self.jitter_ns:
            t += int(self._rng.integers(0, self.jitter_ns + 1))
        call_later(self.env, max(0, t - self.env._now), self._fire)

    def _fire(self, _ev: simpy.Event) -> None:
        data = self._rng.integers(0, 256, self.dlc, dtype=np.uint8).tobytes()
        if self.ctrl.send(Frame(self.can_id, data)):
            self.sent += 1
        else:
            self.dropped += 1
        self._n += 1
        self._arm()


def attach_traffic(env: simpy.Environment, bus: CanBus, cfg: TrafficConfig,
                   rng: np.random.Generator) -> tuple[TrafficNode, ...]:
    """One node per configured source, each with a generator spawned from `rng`."""
    rngs = rng.spawn(len(cfg.ids)) if cfg.ids else []
    return tuple(
        TrafficNode(env, bus, f"TRAFFIC{i}", can_id, period, dlc, cfg.jitter_ns, r)
        for i, (can_id, period, dlc, r) in enumerate(zip(cfg.ids, cfg.period_ns, cfg.dlc,
                                                         rngs, strict=True)))


def bus_load(cfg: TrafficConfig, bitrate: int) -> float:
    """Bus load fraction the sources add, without stuff bits (a lower bound: standard data
    frame = 44 + 8 n bits plus 3 bits of intermission)."""
    return sum((47 + 8 * dlc) * 1e9 / (period * bitrate)
               for period, dlc in zip(cfg.period_ns, cfg.dlc, strict=True))
