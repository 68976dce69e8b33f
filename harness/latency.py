"""Safety reaction latencies from ground truth and the wires (never from firmware reports).

pause latency  the plant's true contact force crossing the pause threshold upwards while the
               robot is moving -> the end of the last ACCn_SETPOINT frame of the first RT
               tick (the set-points following one SYNC) whose set-points equal the previous
               tick's: motion has stopped, as the wire shows it.  Not counted when the relay
               opened first (that is a stop).
stop latency   the true contact force crossing the stop threshold upwards -> the relay's
               contacts opening (the relay model's `relay_open`, the hardware itself).

Crossing instants are interpolated linearly between the plant's truth samples
(`truth.force_n`, every `probes.truth_every_ticks` servo ticks of ACC1).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from firmware import canmatrix as cm

_SETPOINT_IDS = {cm.message(f"{cm.NODE_NAMES[n]}_SETPOINT").frame_id: n for n in cm.ACC_CHANNELS}
_SETPOINT_ORDER = sorted(_SETPOINT_IDS)


@dataclass(frozen=True)
class Tick:
    """The set-point frames of one RT tick as the wire carried them."""

    sync_ns: int  # end of the SYNC frame (simulated ns)
    last_setpoint_ns: int  # end of the tick's last ACCn_SETPOINT frame
    setpoints: tuple[bytes, ...]  # data of ACC1..3_SETPOINT in node order (b"" if absent)


@dataclass
class SetpointTap:
    """Bus listener: groups the ACCn_SETPOINT frames by the SYNC that precedes them."""

    epoch_ns: int
    ticks: list[Tick] = field(default_factory=list)
    _sync: int | None = None
    _frames: dict[int, bytes] = field(default_factory=dict)
    _last: int = 0

    def __call__(self, msg: Any) -> None:
        if msg.is_error_frame:
            return
        cid = msg.arbitration_id
        if cid == cm.SYNC_ID:
            self._close()
            self._sync = msg.timestamp_ns - self.epoch_ns
        elif cid in _SETPOINT_IDS and self._sync is not None:
            self._frames[cid] = bytes(msg.data)
            self._last = msg.timestamp_ns - self.epoch_ns

    def _close(self) -> None:
        if self._sync is not None and self._frames:
            self.ticks.append(Tick(self._sync, self._last,
                                   tuple(self._frames.get(c, b"") for c in _SETPOINT_ORDER)))
        self._frames = {}

    def finish(self) -> list[Tick]:
        """Close the last tick; the ticks seen so far."""
        self._close()
        self._sync = None
        return self.ticks


def upward_crossings(t_ns: np.ndarray, f: np.ndarray, threshold: float) -> list[float]:
    """Instants (ns, interpolated) where f goes from below to at-or-above threshold."""
    below = f < threshold
    idx = np.nonzero(below[:-1] & ~below[1:])[0]
    out = []
    for i in idx.tolist():
        f0, f1 = float(f[i]), float(f[i + 1])
        u = (threshold - f0) / (f1 - f0)
        out.append(float(t_ns[i]) + u * float(t_ns[i + 1] - t_ns[i]))
    return out


def pause_latencies_ms(system: Any, ticks: list[Tick], threshold_n: float) -> list[float]:
    """One latency per upward crossing of the pause threshold while the set-points were
    changing (see the module docstring)."""
    if "truth.force_n" not in system.probes.names or len(ticks) < 3:
        return []
    t, f = system.probes.series("truth.force_n")
    out = []
    sync = np.array([k.sync_ns for k in ticks])
    opens = [e.t_ns for e in system.events.events
             if e.source == "relay" and e.kind == "relay_open"]
    for tc in upward_crossings(t, f, threshold_n):
        k = int(np.searchsorted(sync, tc))  # first tick whose SYNC is after the crossing
        if k < 2 or k >= len(ticks):
            continue
        if ticks[k - 1].setpoints == ticks[k - 2].setpoints:
            continue  # not moving when the force crossed: nothing to stop
        for j in range(k, len(ticks)):
            if any(tc <= x <= ticks[j].sync_ns for x in opens):
                break  # the relay opened first: a stop, not a pause (stop latency)
            if ticks[j].setpoints == ticks[j - 1].setpoints:
                out.append((ticks[j].last_setpoint_ns - tc) / 1e6)
                break
    return out


def stop_latencies_ms(system: Any, threshold_n: float) -> list[float]:
    """One latency per upward crossing of the stop threshold with the power on: to the
    relay's next contact opening."""
    if "truth.force_n" not in system.probes.names:
        return []
    t, f = system.probes.series("truth.force_n")
    opens = sorted(e.t_ns for e in system.events.events
                   if e.source == "relay" and e.kind == "relay_open")
    ons = sorted(e.t_ns for e in system.events.events
                 if e.source == "relay" and e.kind == "power_on")
    out = []
    for tc in upward_crossings(t, f, threshold_n):
        last_on = max((x for x in ons if x <= tc), default=None)
        last_off = max((x for x in opens if x <= tc), default=None)
        if last_on is None or (last_off is not None and last_off > last_on):
            continue  # the power was already off
        nxt = next((x for x in opens if x >= tc), None)
        if nxt is not None:
            out.append((nxt - tc) / 1e6)
    return out


def latency_metrics(system: Any, tap: SetpointTap) -> dict[str, Any]:
    """`pause_latency_ms` / `stop_latency_ms` (the first of each) and the full lists when
    there is more than one; nothing when no threshold was crossed."""
    cfg = system.cfg
    out: dict[str, Any] = {}
    pauses = pause_latencies_ms(system, tap.finish(), cfg.pc.firmware.pause_threshold_n)
    stops = stop_latencies_ms(system, cfg.sp.firmware.stop_threshold_n)
    for name, vals in (("pause_latency_ms", pauses), ("stop_latency_ms", stops)):
        if vals:
            out[name] = vals[0]
            if len(vals) > 1:
                out[name.replace("_ms", "s_ms")] = vals
    return out
