"""Sensor and actuator faults at the register or the wire: encoder counters (primary on the
ACCs, redundant on the Safety Processor), the ACCs' DACs, the SP's A/D channels and the force
sensor's output."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from harness.faults import register
from harness.faults.base import (
    Axis,
    DacAxis,
    Encoder,
    Fault,
    FaultContext,
    Match,
    acc_channel,
    add_filter,
    axis_index,
    axis_node_channel,
    param,
)

CHANNELS = "fx fy fz tx ty tz"


@dataclass(frozen=True)
class _EncoderFault(Fault):
    axis: Axis = param("theta1", "axis whose counter is hit")
    which: Encoder = param("primary", "primary (motor, ACC) or redundant (output shaft, SP)")

    def _filters(self, ctx: FaultContext) -> list[Callable[[int], int]]:
        if self.which == "redundant":
            return ctx.system.sp.encoder_faults[axis_index(self.axis)]
        acc, ch = acc_channel(ctx.system, self.axis)
        return acc.encoder_faults[ch]

    def detected_by(self) -> tuple[Match, ...]:
        a = (("axis", self.axis),)
        return (Match("encoder_mismatch", a), Match("acc_fault", a),
                Match("emcy", tuple(zip(("node", "axis"), axis_node_channel(self.axis),
                                        strict=True))))

    def _install(self, ctx: FaultContext, fn: Callable[[int, int], int]) -> Callable[[], None]:
        """fn(value at the first read after the fault started, value now) -> value read."""
        first: list[int] = []

        def filt(v: int) -> int:
            if not first:
                first.append(v)
            return fn(first[0], v)

        return add_filter(self._filters(ctx), filt)


@register
@dataclass(frozen=True)
class EncoderStuck(_EncoderFault):
    """The counter stops counting: it reads the value it had when the fault began."""

    name = "encoder.stuck"
    summary = "an encoder counter freezes"

    def start(self, ctx: FaultContext) -> Callable[[], None]:
        return self._install(ctx, lambda v0, v: v0)


@register
@dataclass(frozen=True)
class EncoderOffset(_EncoderFault):
    """The counter jumps by a number of counts (a glitch on the index or the count lines)."""

    name = "encoder.offset"
    summary = "an encoder counter reads a constant offset"
    counts: int = param(2000, "offset added to the counter", "counts")

    def start(self, ctx: FaultContext) -> Callable[[], None]:
        k = self.counts
        return self._install(ctx, lambda v0, v: v + k)


@register
@dataclass(frozen=True)
class EncoderCountLoss(_EncoderFault):
    """The counter misses a fraction of the quadrature edges from the fault on (a dirty disc)."""

    name = "encoder.count_loss"
    summary = "an encoder counter misses a fraction of its counts"
    fraction: float = param(0.2, "fraction of the counts lost", "0..1")

    def check(self) -> None:
        if not 0.0 < self.fraction <= 1.0:
            raise ValueError("fraction: must be within (0, 1]")

    def start(self, ctx: FaultContext) -> Callable[[], None]:
        keep = 1.0 - self.fraction
        return self._install(ctx, lambda v0, v: v0 + int((v - v0) * keep))


@dataclass(frozen=True)
class _DacFault(Fault):
    axis: DacAxis = param("z", "axis whose DAC is hit")

    def detected_by(self) -> tuple[Match, ...]:
        a = (("axis", self.axis),)
        return (Match("acc_fault", a), Match("encoder_mismatch", a),
                Match("emcy", tuple(zip(("node", "axis"), axis_node_channel(self.axis),
                                        strict=True))))


@register
@dataclass(frozen=True)
class DacStuck(_DacFault):
    """The DAC's output latch holds the code it had when the fault began (the amplifier
    keeps its last command whatever the servo writes)."""

    name = "dac.stuck"
    summary = "a DAC output freezes at its last code"

    def start(self, ctx: FaultContext) -> Callable[[], None]:
        acc, ch = acc_channel(ctx.system, self.axis)
        held = acc.dac_counts[ch]
        return add_filter(acc.dac_faults[ch], lambda c: held)


@register
@dataclass(frozen=True)
class DacOffset(_DacFault):
    """The DAC's output is offset (a failed reference or a drifting output stage)."""

    name = "dac.offset"
    summary = "a DAC output is offset by a voltage"
    offset_v: float = param(1.0, "offset of the DAC's output", "V")

    def start(self, ctx: FaultContext) -> Callable[[], None]:
        acc, ch = acc_channel(ctx.system, self.axis)
        k = round(self.offset_v / acc._volts_per_count)
        return add_filter(acc.dac_faults[ch], lambda c: c + k)


@dataclass(frozen=True)
class _AdFault(Fault):
    channel: int = param(2, f"A/D channel 0..5 ({CHANNELS})")

    def check(self) -> None:
        if not 0 <= self.channel <= 5:
            raise ValueError("channel: 0..5")

    def detected_by(self) -> tuple[Match, ...]:
        return (Match("force_pause"), Match("force_stop"), Match("pause"), Match("sp_stop"))


@register
@dataclass(frozen=True)
class AdStuck(_AdFault):
    """One A/D channel's converter returns the same code (a stuck sample-and-hold)."""

    name = "adc.stuck"
    summary = "an A/D channel returns a frozen code"

    def start(self, ctx: FaultContext) -> Callable[[], None]:
        ch, held = self.channel, []

        def filt(counts: list[int]) -> list[int]:
            if not held:
                held.append(counts[ch])
            counts = list(counts)
            counts[ch] = held[0]
            return counts

        return add_filter(ctx.system.sp.count_faults, filt)


@register
@dataclass(frozen=True)
class AdOffset(_AdFault):
    """A constant voltage adds to one A/D channel's input (a ground shift)."""

    name = "adc.offset"
    summary = "an A/D channel's input is offset"
    offset_v: float = param(0.5, "offset at the A/D input", "V")

    def start(self, ctx: FaultContext) -> Callable[[], None]:
        ch, off = self.channel, self.offset_v

        def filt(volts: list[float]) -> list[float]:
            volts[ch] += off
            return volts

        return add_filter(ctx.system.sp.volt_faults, filt)


@register
@dataclass(frozen=True)
class AdNoise(_AdFault):
    """White noise adds to one A/D channel's input (a broken shield)."""

    name = "adc.noise"
    summary = "an A/D channel's input picks up white noise"
    std_v: float = param(0.2, "standard deviation of the noise", "V")

    def check(self) -> None:
        super().check()
        if self.std_v <= 0:
            raise ValueError("std_v: must be > 0")

    def start(self, ctx: FaultContext) -> Callable[[], None]:
        ch, std, normal = self.channel, self.std_v, ctx.rng.normal

        def filt(volts: list[float]) -> list[float]:
            volts[ch] += float(normal(0.0, std))
            return volts

        return add_filter(ctx.system.sp.volt_faults, filt)


@register
@dataclass(frozen=True)
class ForceDrift(_AdFault):
    """The force sensor's output offset drifts linearly from the fault on (a strain-gauge
    bridge warming up or a cracked gauge)."""

    name = "force.drift"
    summary = "a force-sensor output's offset drifts"
    rate_v_per_s: float = param(0.5, "drift rate of the sensor output", "V/s")

    def start(self, ctx: FaultContext) -> Callable[[], None]:
        ch, rate, env, t0 = self.channel, self.rate_v_per_s, ctx.system.env, ctx.now_ns

        def filt(volts: list[float]) -> list[float]:
            volts[ch] += rate * (env.now - t0) * 1e-9
            return volts

        return add_filter(ctx.system.sp.volt_faults, filt)
