"""`--bridge INTERFACE:CHANNEL`: a python-can bus joined to the emulated bus (docs/live.md).

The bridge has no thread of its own.  The pacer (`harness.live.LiveRunner`, one thread) hands
it every emulated frame at its paced instant (`_send`) and polls it at every slice boundary
(`poll`): everything that arrived is read without blocking and queued in the bridge's foreign
node at its arrival instant, taken from the receive timestamp the interface gives (the
kernel's, for `udp_multicast` and `socketcan`), so it does not depend on when it is read.

Why no reader thread: a thread that reads while the simulation computes has to win the GIL
back after every socket call, up to the interpreter's switch interval (5 ms) each, so it
drains at most ~100-200 datagrams/s while the emulation sends more; the datagrams pile up in
the socket's receive buffer and, once it is full, the kernel drops them (counted in
/proc/net/udp).  That is what lost frames on `udp_multicast` loopback, more often on an idle
machine, where the emulation sends faster.

`udp_multicast` specifics (python-can hands every sender its own datagrams back and cannot
switch that off): each outgoing message carries the bridge's own tag as its `channel` (part
of python-can's packed message), and the bridge drops exactly the datagrams carrying it, so
an echo is never taken for an outside frame, however many datagrams are lost or reordered.
Its socket's receive buffer is enlarged to `RCVBUF_BYTES` (up to the kernel's rmem_max), so
a burst that arrives while a slice computes waits in the kernel, not on the floor.
"""

from __future__ import annotations

import os
import socket
import time
import uuid
from typing import TYPE_CHECKING

import can

from emulator.can.frame import Frame
from harness.errors import UsageError

if TYPE_CHECKING:
    from harness.live import LiveRunner

RCVBUF_BYTES = 4 << 20  # asked for the udp socket; Linux grants min(this, rmem_max) x 2


def enlarge_rcvbuf(bus: can.BusABC, nbytes: int = RCVBUF_BYTES) -> int | None:
    """Ask for an ``nbytes`` receive buffer on a socket-based bus; the granted size (bytes,
    as the kernel accounts it), or None if the bus has no socket."""
    try:
        fd = bus.fileno()
    except (NotImplementedError, AttributeError):
        return None
    if fd is None or fd < 0:
        return None
    sock = socket.socket(fileno=os.dup(fd))  # the same socket, through its own descriptor
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, nbytes)
        return sock.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF)
    finally:
        sock.close()


class Bridge:
    """A python-can bus (``INTERFACE:CHANNEL``) joined to the emulated bus."""

    def __init__(self, runner: LiveRunner, spec: str) -> None:
        interface, _, channel = spec.partition(":")
        if not interface or not channel:
            raise UsageError(f"--bridge {spec!r}: expected INTERFACE:CHANNEL, e.g. "
                             "virtual:robodoc or socketcan:vcan0")
        try:
            self.bus = can.Bus(interface=interface, channel=channel)
        except (can.CanError, ImportError, OSError, ValueError) as exc:
            raise UsageError(f"--bridge {spec!r}: {exc}") from None
        self.endpoint = runner.endpoint(f"bridge:{spec}", self._send)
        runner.pollers.append(self.poll)
        self._tag: str | None = None
        self.rcvbuf_bytes: int | None = None
        if interface == "udp_multicast":
            self._tag = f"robodoc-bridge-{uuid.uuid4().hex[:12]}"
            self.rcvbuf_bytes = enlarge_rcvbuf(self.bus)
        # time.time() (receive timestamps) to perf_counter (the pacer's clock)
        self._epoch_offset_ns = time.time_ns() - time.perf_counter_ns()
        self.tx_errors = 0
        self.rx_errors = 0
        self.echoes = 0  # own datagrams handed back by udp_multicast, dropped

    def poll(self) -> None:
        """Move everything that has arrived into the emulation (never blocks)."""
        now = time.perf_counter_ns()
        while True:
            try:
                msg = self.bus.recv(timeout=0)
            except can.CanError:
                self.rx_errors += 1  # (an undecodable datagram): the rest at the next poll
                return
            if msg is None:
                return
            if msg.is_error_frame:
                continue
            if self._tag is not None and msg.channel == self._tag:
                self.echoes += 1
                continue
            stamp = round(msg.timestamp * 1e9) - self._epoch_offset_ns if msg.timestamp \
                else now
            self.endpoint.put(msg, min(stamp, now))

    def _send(self, frame: Frame, _t_ns: int) -> None:
        msg = can.Message(arbitration_id=frame.can_id, is_extended_id=frame.extended,
                          is_remote_frame=frame.rtr, dlc=frame.dlc,
                          data=b"" if frame.rtr else frame.data, channel=self._tag)
        try:
            self.bus.send(msg)
        except can.CanError:
            self.tx_errors += 1

    def stats(self) -> dict[str, int | str | None]:
        """For summary.json: frames in, echoes dropped, errors, the udp receive buffer."""
        return {"frames_in": self.endpoint.received, "echoes": self.echoes,
                "tx_errors": self.tx_errors, "rx_errors": self.rx_errors,
                "rcvbuf_bytes": self.rcvbuf_bytes}

    def close(self) -> None:
        self.bus.shutdown()
