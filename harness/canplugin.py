"""The ``robodoc`` python-can interface: ``can.Bus(interface="robodoc", channel=...)``.

Any python-can program (``python -m can.viewer -i robodoc -c idle``, ``can.logger``, the
``canopen`` library) gets a live emulation in its own process, paced against the wall clock,
without a kernel CAN device.  ``channel`` is a built-in scenario name or ``idle`` (the system
boots, the PC starts the network and waits: the robot stays unpowered); after a scenario has
finished the emulation keeps running idle until the last bus on it is shut down.  Every bus
opened on the same channel in one process joins the same emulation as its own foreign node,
so two programs can talk to each other and to the boards.  Between processes, run
``robodoc-emu run --bridge udp_multicast:ADDR`` instead (docs/live.md).

Keyword arguments: ``seed`` (0), ``factor`` (simulated s per wall s, 1.0), ``overrides``
(``{"bus.bitrate": 500000}`` as with ``--set``), ``receive_own_messages`` (False).
"""

from __future__ import annotations

import queue
import threading
from typing import Any

import can

from emulator.can.frame import Frame
from harness.live import LiveRunner

IDLE = "idle"


class LiveEmulation:
    """One emulation paced in a background thread, shared by the buses on its channel."""

    def __init__(self, channel: str, seed: int, factor: float,
                 overrides: dict[str, Any]) -> None:
        from emulator.system import build_system
        from harness.run import RunSpec, configure
        from harness.scenarios.base import Operator

        name = "move" if channel == IDLE else channel
        scenario, cfg = configure(RunSpec(name, seed, tuple(overrides.items())))
        self.channel = channel
        self.system = build_system(cfg, seed)
        self.runner = LiveRunner(self.system, factor)
        self.lock = threading.Lock()
        self.buses: list[RobodocBus] = []
        self.error: BaseException | None = None
        if channel != IDLE:
            self.system.env.process(scenario.script(Operator(self.system)))
        self._thread = threading.Thread(target=self._run, name=f"robodoc-{channel}",
                                        daemon=True)

    def start(self) -> None:
        self._thread.start()

    def _run(self) -> None:
        try:
            self.runner.run()
        except BaseException as exc:  # noqa: BLE001 - kept for the buses to report
            self.error = exc
        finally:
            self.runner.finish()

    def stop(self) -> None:
        self.runner.stop()
        self._thread.join(timeout=5.0)


_EMULATIONS: dict[str, LiveEmulation] = {}
_REGISTRY_LOCK = threading.Lock()


class RobodocBus(can.BusABC):
    """A python-can bus on a live emulation (see the module docstring)."""

    def __init__(self, channel: Any = IDLE, seed: int = 0, factor: float = 1.0,
                 overrides: dict[str, Any] | None = None,
                 receive_own_messages: bool = False, **kwargs: Any) -> None:
        channel = str(channel or IDLE)
        self.channel_info = f"robodoc emulation {channel!r}"
        self._rx: queue.Queue[can.Message] = queue.Queue()
        self._own = receive_own_messages
        with _REGISTRY_LOCK:
            emu = _EMULATIONS.get(channel)
            fresh = emu is None
            if fresh:
                emu = LiveEmulation(channel, seed, factor, dict(overrides or {}))
                _EMULATIONS[channel] = emu
            self.emulation = emu
            with emu.runner.lock:  # attach between two slices
                self._endpoint = emu.runner.endpoint(f"robodoc:{len(emu.buses)}", self._emit)
            emu.buses.append(self)
            if fresh:
                emu.start()
        super().__init__(channel=channel, **kwargs)

    @property
    def system(self) -> Any:
        """The emulated system (for tests and tools in the same process)."""
        return self.emulation.system

    def _emit(self, frame: Frame, t_ns: int) -> None:
        bus = self.emulation.system.bus
        self._rx.put(can.Message(
            timestamp=(bus.epoch_ns + t_ns) / 1e9, arbitration_id=frame.can_id,
            is_extended_id=frame.extended, is_remote_frame=frame.rtr, dlc=frame.dlc,
            data=b"" if frame.rtr else frame.data, channel=bus.name, is_rx=True))

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if self.emulation.error is not None:
            raise can.CanOperationError(f"the emulation stopped: {self.emulation.error!r}")
        self._endpoint.put(msg)
        if self._own:
            self._rx.put(msg)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        try:
            return self._rx.get(timeout=timeout), False
        except queue.Empty:
            return None, False

    def shutdown(self) -> None:
        emu = self.emulation
        with _REGISTRY_LOCK:
            if self in emu.buses:
                emu.buses.remove(self)
            last = not emu.buses
            if last:
                _EMULATIONS.pop(emu.channel, None)
        if last:
            emu.stop()
        super().shutdown()
