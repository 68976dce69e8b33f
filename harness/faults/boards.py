"""Board and interconnect faults: DPM word corruption and a stuck semaphore, a welded relay,
the PC's real-time loop overrunning or losing ticks, a board halted or reset, a drifting
oscillator.  Each acts on a hardware model (memory, contactor, timer, CPU, crystal)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

from emulator.clock import Oscillator
from firmware import dpm_map as dm
from harness.faults import register
from harness.faults.base import (
    NODE_OF_BOARD,
    BoardName,
    Fault,
    FaultContext,
    Match,
    add_filter,
    board,
    node_matches,
    param,
)


def _board_matches(name: str) -> tuple[Match, ...]:
    out = node_matches(name)
    if name == "PC":
        out += (Match("pc_watchdog"),)
    if name == "SP":
        out += (Match("force_stale"),)
    return out


@register
@dataclass(frozen=True)
class DpmCorrupt(Fault):
    """A DPM word reads with some bits flipped (a failing memory cell or data line)."""

    name = "dpm.corrupt"
    summary = "a dual-port memory word reads with bits flipped"
    addr: int = param(dm.FORCE_FT + 2, "word address (default: the scaled Fz word)")
    xor_mask: int = param(0x0400, "bits flipped in the value read")
    reader: Literal["any", "PC", "SP"] = param("PC", "port whose reads are corrupted")

    def check(self) -> None:
        if not 0 <= self.addr < dm.DPM_WORDS:
            raise ValueError(f"addr: 0..{dm.DPM_WORDS - 1}")
        if not 0 < self.xor_mask <= 0xFFFF:
            raise ValueError("xor_mask: 1..0xFFFF")

    def start(self, ctx: FaultContext) -> Callable[[], None]:
        addr, mask, who = self.addr, self.xor_mask, self.reader

        def filt(port: str, a: int, value: int, t_ns: int) -> int:
            if a == addr and (who == "any" or port == who):
                return value ^ mask
            return value

        return add_filter(ctx.system.dpm.faults, filt)


@register
@dataclass(frozen=True)
class DpmSemaphoreStuck(Fault):
    """A hardware semaphore reads as taken to every requester."""

    name = "dpm.sem_stuck"
    summary = "a DPM hardware semaphore stays taken"
    sem: int = param(dm.SEM_FORCE, "semaphore number (default: the force block's)")

    def check(self) -> None:
        if not 0 <= self.sem < dm.N_SEMAPHORES:
            raise ValueError(f"sem: 0..{dm.N_SEMAPHORES - 1}")

    def start(self, ctx: FaultContext) -> Callable[[], None]:
        stuck = ctx.system.dpm.stuck_semaphores
        stuck.add(self.sem)
        return lambda: stuck.discard(self.sem)

    def detected_by(self) -> tuple[Match, ...]:
        return (Match("force_stale"), Match("fault", (("reason", "force_stale"),)))


@register
@dataclass(frozen=True)
class RelayWelded(Fault):
    """The motor power relay's contacts weld: the rail stays live when the coil drops."""

    name = "relay.welded"
    summary = "the motor power relay's contacts weld"

    def start(self, ctx: FaultContext) -> Callable[[], None]:
        relay = ctx.system.relay
        relay.weld()

        def unweld() -> None:
            relay.welded = False

        return unweld

    def detected_by(self) -> tuple[Match, ...]:
        return (Match("relay_not_open"),)


@register
@dataclass(frozen=True)
class PcOverrun(Fault):
    """Each real-time tick of the PC computes longer (a runaway task): ticks overrun."""

    name = "pc.overrun"
    summary = "the PC's real-time loop computes longer than its period"
    extra_ms: float = param(25.0, "extra compute time per tick", "ms")

    def check(self) -> None:
        if self.extra_ms <= 0:
            raise ValueError("extra_ms: must be > 0")

    def start(self, ctx: FaultContext) -> Callable[[], None]:
        pc = ctx.system.pc
        extra = round(self.extra_ms * 1e6)
        pc.extra_compute_ns += extra

        def undo() -> None:
            pc.extra_compute_ns -= extra

        return undo

    def detected_by(self) -> tuple[Match, ...]:
        return (Match("rt_overrun"), Match("pc_watchdog"))


@register
@dataclass(frozen=True)
class PcMissedTicks(Fault):
    """The PC's timer interrupt is lost for a number of consecutive ticks."""

    name = "pc.missed_ticks"
    summary = "the PC's real-time timer interrupt is lost for N ticks"
    ticks: int = param(5, "consecutive ticks lost", "ticks")

    def check(self) -> None:
        if self.ticks < 1:
            raise ValueError("ticks: must be >= 1")

    def start(self, ctx: FaultContext) -> Callable[[], None]:
        pc, left = ctx.system.pc, [self.ticks]

        def lost() -> None:  # the interrupt line: nothing reaches the CPU
            left[0] -= 1
            if left[0] <= 0:
                restore()

        def restore() -> None:
            if pc.interrupt is lost:
                pc.interrupt = pc.on_timer  # the PC's own handler again

        pc.interrupt = lost
        return restore

    def detected_by(self) -> tuple[Match, ...]:
        return (Match("pc_watchdog"), Match("heartbeat_lost", (("node", NODE_OF_BOARD["PC"]),)))


@register
@dataclass(frozen=True)
class BoardHalt(Fault):
    """A board's CPU stops (a crash): no handler runs, its outputs hold their last values."""

    name = "board.halt"
    summary = "a board's CPU halts"
    board: BoardName = param("ACC1", "the board")

    def start(self, ctx: FaultContext) -> Callable[[], None]:
        b = board(ctx.system, self.board)
        b.halted = True

        def resume() -> None:
            b.halted = False

        return resume

    def detected_by(self) -> tuple[Match, ...]:
        return _board_matches(self.board)


@register
@dataclass(frozen=True)
class BoardReset(Fault):
    """A board resets (a brown-out or a watchdog): its outputs go to their reset state (relay
    permit low, amplifiers disabled, DACs at zero), its CPU is held for `down_ms`, then its
    firmware starts again from its reset handler."""

    name = "board.reset"
    summary = "a board resets and reboots"
    board: BoardName = param("ACC1", "the board")
    down_ms: float = param(50.0, "time held in reset", "ms")

    def check(self) -> None:
        if self.down_ms < 0:
            raise ValueError("down_ms: must be >= 0")

    def start(self, ctx: FaultContext) -> Callable[[], None]:
        system, b = ctx.system, board(ctx.system, self.board)
        b.halted = True
        if b is system.sp:
            system.relay.set_permit(False)
        elif b in system.accs:
            for ch in (0, 1):
                b.set_amp_enable(ch, False)
                b.write_dac(ch, 0)

        def release(_ev: object) -> None:
            b.halted = False
            b.report("boot")
            b.firmware.on_reset()

        ev = system.env.timeout(round(self.down_ms * 1e6))
        ev.callbacks.append(release)
        return lambda: None  # a reset is over once the board has rebooted

    def detected_by(self) -> tuple[Match, ...]:
        return (*_board_matches(self.board),
                Match("node_reboot", (("node", NODE_OF_BOARD[self.board]),)))


@register
@dataclass(frozen=True)
class ClockDrift(Fault):
    """A board's crystal changes frequency (ageing, temperature): its ticks and its clock run
    fast or slow by `ppm` more than before, from the fault on, without a jump."""

    name = "clock.drift"
    summary = "a board's oscillator frequency shifts"
    board: BoardName = param("ACC1", "the board")
    ppm: float = param(500.0, "added frequency error", "ppm")

    def check(self) -> None:
        if not -5000.0 <= self.ppm <= 5000.0:
            raise ValueError("ppm: -5000..5000")

    def start(self, ctx: FaultContext) -> Callable[[], None]:
        b = board(ctx.system, self.board)
        old = b.osc

        def rebase(ppm: float) -> Oscillator:
            # Tick b._n (the one the timer is armed for) stays where the old crystal put it,
            # so the tick train bends at the change instead of jumping.
            cur, n = b.osc, b._n
            probe = Oscillator(cur.period_ns, ppm, 0)
            return Oscillator(cur.period_ns, ppm, cur.tick_time(n) - probe.tick_time(n))

        b.osc = rebase(old.ppm + self.ppm)
        return lambda: setattr(b, "osc", rebase(old.ppm))
