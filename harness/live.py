"""Live mode: a run paced against the wall clock, bridged to python-can buses.

`LiveRunner` advances simulated time in slices of `slice_ns` and waits for the wall clock
between them (simulated ns = wall ns x `factor`), one slice ahead so that frames can leave at
their paced instant.  When the emulation is slower than asked it does not fail: it reports
lateness (how late each frame, or each slice without frames, went out) and the achieved factor.

Outside endpoints (`Endpoint`: a bridged python-can bus, or the `robodoc` python-can
interface) are foreign nodes on the emulated bus: every frame another node sends goes out to
them at its paced time; every frame they send is timestamped on arrival (wall clock mapped to
simulated time) and queued in their own controller, arbitrating like any other node.  Their
queues are unbounded (a backlog in front of the controller), so a burst sent while the
emulation is behind arrives in full.
"""

from __future__ import annotations

import gc
import os
import queue
import sys
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import can
import numpy as np
import simpy
from simpy.core import StopSimulation

from emulator.can.frame import Frame
from harness.errors import UsageError

SWITCH_INTERVAL_S = 0.0005  # the interpreter's thread switch interval during a paced run

Emit = Callable[[Any, int], None]  # (frame or message, simulated ns) at the paced instant


@dataclass(frozen=True)
class LiveStats:
    """What a paced run achieved (lateness in wall-clock microseconds)."""

    factor: float
    achieved_factor: float
    sim_s: float
    wall_s: float
    samples: int
    lateness_p50_us: float
    lateness_p99_us: float
    lateness_max_us: float

    def as_json(self) -> dict[str, float]:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


class Endpoint:
    """One outside party on the emulated bus: a foreign node with an unbounded inbox."""

    def __init__(self, runner: LiveRunner, name: str, emit: Emit) -> None:
        self.runner = runner
        self.name = name
        self.emit = emit
        self.inbox: queue.SimpleQueue[tuple[int, can.Message]] = queue.SimpleQueue()
        self._backlog: deque[Frame] = deque()
        bus = runner.system.bus
        self.ctrl = bus.attach(name, on_receive=self._from_bus, on_tx_done=self._refill)
        self.received = 0  # frames that came in from outside
        self.rejected = 0

    def put(self, msg: can.Message, wall_ns: int | None = None) -> None:
        """Thread-safe: a frame from outside that arrived at ``wall_ns`` (perf_counter ns;
        default now)."""
        self.inbox.put((time.perf_counter_ns() if wall_ns is None else wall_ns, msg))

    def _from_bus(self, frame: Frame, t_ns: int) -> None:
        self.runner.schedule_out(t_ns, self.emit, frame)

    def _refill(self, _frame: Frame, _t_ns: int) -> None:
        while self._backlog and self.ctrl.pending < self.ctrl.tx_queue_len:
            if not self.ctrl.send(self._backlog.popleft()):
                break

    def drain(self) -> None:
        """Move arrived frames into the emulation at their arrival instant (or now)."""
        env = self.runner.env
        while True:
            try:
                wall_ns, msg = self.inbox.get_nowait()
            except queue.Empty:
                return
            self.received += 1
            try:
                frame = Frame(msg.arbitration_id, b"" if msg.is_remote_frame else bytes(msg.data),
                              extended=msg.is_extended_id, rtr=msg.is_remote_frame,
                              dlc=msg.dlc if msg.is_remote_frame else -1)
            except ValueError:
                self.rejected += 1  # not a classic CAN frame (e.g. CAN FD): cannot enter
                continue
            at = max(env.now, self.runner.sim_at(wall_ns))
            self.runner.system.bus.call_at(at, lambda _e, f=frame: self._queue(f))

    def _queue(self, frame: Frame) -> None:
        if self._backlog or not self.ctrl.send(frame):
            self._backlog.append(frame)


class LiveRunner:
    """Runs ``system`` paced against the wall clock (see the module docstring).

    One thread does everything: it steps the simulation event by event and, between two
    events, hands out every frame whose paced instant has come, so a frame is late by at most
    the wall time of one event (a second thread would wait for the GIL while the simulation
    computes: up to the interpreter's switch interval, 5 ms, per frame).  A slice may start
    once the wall clock is one slice before its start (simulated time runs at most one slice
    ahead); the wait in between hands out frames as they come due.
    """

    def __init__(self, system: Any, factor: float = 1.0, slice_ns: int = 1_000_000) -> None:
        if not factor > 0:
            raise UsageError(f"--factor {factor}: must be positive")
        self.system = system
        self.env: simpy.Environment = system.env
        self.factor = factor
        self.slice_ns = slice_ns
        self.endpoints: list[Endpoint] = []
        # Called at every slice boundary: bridges move what arrived into their endpoint.
        self.pollers: list[Callable[[], None]] = []
        # Frames (and frame-less slice ends) computed, in time order:
        # (paced wall instant, simulated ns, emit or None, item).
        self._out: deque[tuple[int, int, Emit | None, Any]] = deque()
        self._lateness_ns: list[int] = []
        self._lead_ns = round(slice_ns / factor)  # one slice ahead of the wall clock
        self._wall0 = 0
        self._sim0 = 0
        self._started = False
        self._switch_s = 0.0
        self.stopped = threading.Event()
        # Held while a slice is computed: other threads attach endpoints between slices.
        self.lock = threading.Lock()

    # -- clock ---------------------------------------------------------------------------
    def due_wall(self, t_sim: int) -> int:
        """Wall-clock instant (perf_counter ns) at which simulated ``t_sim`` is due."""
        return self._wall0 + self._lead_ns + round((t_sim - self._sim0) / self.factor)

    def sim_at(self, wall_ns: int) -> int:
        """Simulated instant corresponding to wall-clock ``wall_ns``."""
        return self._sim0 + round((wall_ns - self._wall0 - self._lead_ns) * self.factor)

    def endpoint(self, name: str, emit: Emit) -> Endpoint:
        ep = Endpoint(self, name, emit)
        self.endpoints.append(ep)
        return ep

    def schedule_out(self, t_ns: int, emit: Emit, item: Any) -> None:
        """Hand ``item`` (a frame, a trace message) to ``emit`` at the paced instant of
        simulated ``t_ns`` (calls come in time order: the bus's listeners)."""
        self._out.append((self.due_wall(t_ns), t_ns, emit, item))

    # -- running -------------------------------------------------------------------------
    def run(self, until: simpy.Event | None = None, until_ns: int | None = None) -> None:
        """Advance until the event fires, ``until_ns``, or `stop()`."""
        env = self.env
        if not self._started:
            # The objects built so far (the whole system) live for the run: out of the
            # collector's scans, an oldest-generation collection no longer stops the pacer
            # for ~100 ms (undone in `finish`).
            gc.collect()
            gc.freeze()
            # Another thread of this process (a python-can program on the `robodoc`
            # interface, a bridge's far side in a test) waits this long at most for the GIL
            # when the pacer releases it (a socket call, a sleep): 5 ms by default, which
            # turns every such call into a stall of the pacer or of that thread.
            self._switch_s = sys.getswitchinterval()
            sys.setswitchinterval(SWITCH_INTERVAL_S)
            self._wall0 = time.perf_counter_ns()
            self._sim0 = env.now
            self._started = True
        if until is not None:
            if until.processed:  # (a Timeout is "triggered" from its creation on)
                return
            until.callbacks.append(StopSimulation.callback)
        while not self.stopped.is_set():
            # The slice [now, target) may start one slice (the lead) before it is due.
            self._wait(self.due_wall(env.now) - self._lead_ns)
            target = env.now + self.slice_ns
            if until_ns is not None:
                target = min(target, until_ns)
            for poll in self.pollers:
                poll()
            with self.lock:
                for ep in self.endpoints:
                    ep.drain()
                n_out = len(self._out)
                self._advance(target)
            if len(self._out) == n_out:  # a slice without frames: its end must be on time
                self._out.append((self.due_wall(env.now), env.now, None, None))
            if (until is not None and until.processed) or (
                    until_ns is not None and env.now >= until_ns):
                return

    def _advance(self, target: int) -> None:
        """Process the events before ``target`` one by one, handing out due frames between
        them, then move the clock to ``target`` (or stop at the run's end event)."""
        env, out, clock = self.env, self._out, time.perf_counter_ns
        peek, step = env.peek, env.step
        try:
            while peek() < target:
                step()
                if out and clock() >= out[0][0]:
                    self._emit_due()
            env.run(until=target)  # (events at ``target`` that env.run would process too)
        except StopSimulation:
            pass  # the run's end event fired

    def _emit_due(self) -> None:
        out, clock = self._out, time.perf_counter_ns
        now = clock()
        while out and out[0][0] <= now:
            due, t_ns, emit, item = out.popleft()
            self._lateness_ns.append(now - due)
            if emit is not None:
                emit(item, t_ns)
            now = clock()

    def _wait(self, wall_ns: int) -> None:
        """Sleep until ``wall_ns``, handing out frames as they come due meanwhile."""
        out, clock = self._out, time.perf_counter_ns
        while True:
            now = clock()
            nxt = min(wall_ns, out[0][0]) if out else wall_ns
            if nxt > now:
                time.sleep((nxt - now) / 1e9)
            if out:
                self._emit_due()
            if clock() >= wall_ns:
                return

    def finish(self) -> None:
        """Hand out every computed frame at its paced instant (call once, after `run`)."""
        while self._out:
            self._wait(self._out[-1][0])
        if self._started:
            gc.unfreeze()
            sys.setswitchinterval(self._switch_s)

    def stop(self) -> None:
        """Thread-safe: end `run` after the current slice."""
        self.stopped.set()

    def stats(self) -> LiveStats:
        wall_s = (time.perf_counter_ns() - self._wall0) / 1e9 if self._started else 0.0
        sim_s = (self.env.now - self._sim0) / 1e9
        late = np.asarray(self._lateness_ns or [0], dtype=float) / 1e3
        return LiveStats(self.factor, sim_s / wall_s if wall_s > 0 else 0.0, sim_s, wall_s,
                         len(self._lateness_ns), float(np.percentile(late, 50)),
                         float(np.percentile(late, 99)), float(late.max()))


# -- the `run` command's live options ---------------------------------------------------------
@dataclass(frozen=True)
class LiveOptions:
    """`run --realtime [--factor F] [--bridge I:C]... [--candump OUT]`."""

    realtime: bool = False
    factor: float = 1.0
    bridges: tuple[str, ...] = ()
    candump: str | None = None  # "-" for stdout, else a file path

    @property
    def paced(self) -> bool:
        return self.realtime or bool(self.bridges)


def add_live_arguments(parser: Any) -> None:
    """The live-mode options of `robodoc-emu run` (one argparse group)."""
    g = parser.add_argument_group("live mode (docs/live.md)")
    g.add_argument("--realtime", action="store_true",
                   help="pace simulated time against the wall clock; lateness is reported in "
                        "summary.json (live), a slow emulation does not fail")
    g.add_argument("--factor", type=float, default=1.0, metavar="F",
                   help="with --realtime: simulated seconds per wall-clock second (default 1)")
    g.add_argument("--bridge", action="append", default=[], metavar="INTERFACE:CHANNEL",
                   help="join a python-can bus (socketcan:vcan0, virtual:NAME, "
                        "udp_multicast:ADDR ...); implies --realtime (repeatable)")
    g.add_argument("--candump", metavar="OUT", default=None,
                   help="stream candump -L lines to OUT ('-': stdout) as frames end")


def live_options(args: Any) -> LiveOptions | None:
    """The parsed options, or None when no live option is given."""
    opts = LiveOptions(args.realtime, args.factor, tuple(args.bridge), args.candump)
    if not opts.factor > 0:
        raise UsageError(f"--factor {opts.factor}: must be positive")
    if opts.factor != 1.0 and not opts.paced:
        raise UsageError("--factor needs --realtime (or --bridge)")
    if not (opts.paced or opts.candump):
        return None
    return opts


class LiveSession:
    """The live part of one run: pacing, bridges, candump stream."""

    def __init__(self, system: Any, opts: LiveOptions, stdout: Any) -> None:
        from harness.bridge import Bridge
        from harness.tracewriter import CandumpLogWriter

        self.opts = opts
        self.system = system
        self.runner = LiveRunner(system, opts.factor) if opts.paced else None
        self.bridges = [Bridge(self.runner, b) for b in opts.bridges] if self.runner else []
        self._stream = None
        self._writer = None
        self._broken = False
        self.stopped_by: str | None = None  # why the run ended before its scenario
        if opts.candump:
            try:
                self._stream = stdout if opts.candump == "-" else open(  # noqa: SIM115
                    opts.candump, "w", encoding="ascii", newline="\n")
            except OSError as exc:
                raise UsageError(f"--candump {opts.candump}: {exc.strerror or exc}") from None
            self._writer = CandumpLogWriter(self._stream, channel=system.bus.name)
            system.bus.add_listener(self._on_trace)

    def _on_trace(self, msg: Any) -> None:
        if self.runner is not None:
            self.runner.schedule_out(msg.timestamp_ns - self.system.bus.epoch_ns, self._write,
                                     msg)
        else:
            self._write(msg, 0)

    def _write(self, msg: Any, _t_ns: int) -> None:
        if self._broken:
            return
        try:
            self._writer.on_message_received(msg)
            self._stream.flush()  # live: a reader on the pipe sees each frame as it ends
        except BrokenPipeError:
            # The reader left (`... | head`): that ends the run, as it ends the command.
            self._broken = True
            self.stopped_by = f"the --candump {self.opts.candump} reader left (broken pipe)"
            if self.opts.candump == "-":  # the CLI's broken-pipe policy: quiet from here on
                os.dup2(os.open(os.devnull, os.O_WRONLY), self._stream.fileno())
            if self.runner is not None:
                self.runner.stop()
            else:
                raise StopSimulation(None) from None  # we are inside env.run (a listener)

    def run(self, until: simpy.Event) -> None:
        if self.runner is None:
            self.system.env.run(until=until)
        else:
            self.runner.run(until)

    def close(self) -> None:
        if self.runner is not None:
            self.runner.finish()
        for b in self.bridges:
            b.close()
        if self._stream is not None and self.opts.candump != "-":
            self._stream.close()

    def summary(self) -> dict[str, Any]:
        out: dict[str, Any] = {"realtime": self.opts.paced, "bridges": list(self.opts.bridges),
                               "candump": self.opts.candump}
        if self.runner is not None:
            out.update(self.runner.stats().as_json())
            out["frames_in"] = sum(b.endpoint.received for b in self.bridges)
            out["bridge_stats"] = [b.stats() for b in self.bridges]
        return out
