"""Saturated-bus micro-benchmark of the virtual CAN bus (no side effects on import)."""

from __future__ import annotations

import statistics
import time
from typing import Any

import simpy

from emulator.can import CanBus, Frame


def _run_once(n_frames: int, n_nodes: int, with_listener: bool) -> tuple[float, int]:
    """One saturated run: every node keeps its TX queue topped up from its TX-done callback."""
    env = simpy.Environment()
    bus = CanBus(env)
    if with_listener:
        sink: list[Any] = []
        bus.add_listener(sink.append)
    per_node = n_frames // n_nodes
    for i in range(n_nodes):
        frames = [Frame(0x181 + i + 0x100 * (k % 4), bytes([k & 0xFF, i]) * 4)
                  for k in range(per_node)]
        it = iter(frames)
        ctrl = bus.attach(f"N{i}", on_receive=lambda f, t: None, tx_queue_len=8)

        def refill(_f: Frame, _t: int, ctrl: Any = ctrl, it: Any = it) -> None:
            nxt = next(it, None)
            if nxt is not None:
                ctrl.send(nxt)

        ctrl.on_tx_done = refill
        for _ in range(4):
            refill(frames[0], 0)
    steps = 0
    t0 = time.perf_counter()
    while env.peek() != float("inf"):
        env.step()
        steps += 1
    wall = time.perf_counter() - t0
    assert bus.frames_ok == per_node * n_nodes
    return wall, steps


def bench_saturated_bus(n_frames: int = 20000, repeats: int = 5, n_nodes: int = 5,
                        with_listener: bool = True) -> dict[str, Any]:
    """Frames per wall second (median over ``repeats``) and SimPy events per frame."""
    walls, steps = [], 0
    for _ in range(repeats):
        wall, steps = _run_once(n_frames, n_nodes, with_listener)
        walls.append(wall)
    frames = (n_frames // n_nodes) * n_nodes
    med = statistics.median(walls)
    return {
        "frames": frames,
        "repeats": repeats,
        "nodes": n_nodes,
        "listener": with_listener,
        "wall_s_median": med,
        "frames_per_s": frames / med,
        "events_per_frame": steps / frames,
    }


if __name__ == "__main__":
    import json

    print(json.dumps({"with_listener": bench_saturated_bus(),
                      "no_listener": bench_saturated_bus(with_listener=False)}, indent=2))
