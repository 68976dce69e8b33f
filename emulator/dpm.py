"""Dual-port memory with per-port access time and hardware semaphores.

Each port (the Safety Processor's and the PC's) performs word accesses one after another,
each taking that port's access time.  A firmware handler runs in zero simulated time, but the
words it writes become visible only at the instants their accesses complete, and the words it reads
are taken at the instants their accesses complete.  So a reader whose block read overlaps a
writer's block write sees some old and some new words (a torn block) unless both sides hold
the semaphore, exactly as on the real part.  No SimPy events are needed: every word keeps the
short history of its recent writes with their commit times.
"""

from __future__ import annotations

from bisect import insort
from collections.abc import Callable
from dataclasses import dataclass

from firmware.dpm_map import MAP, N_SEMAPHORES


@dataclass(frozen=True)
class DpmConfig:
    """Dual-port memory timing."""

    words: int = 0x400
    # One 16-bit access, including the CPU's work around it.  The SP scales and stores each
    # value in turn (slow per word); the PC copies the block in a tight loop (fast).  A PC read
    # that starts after an SP block write has begun therefore overtakes it: the first words
    # are new, the last ones still old, a torn block, unless both sides hold the semaphore.
    sp_access_ns: int = 1_000
    pc_access_ns: int = 300
    semaphores: int = 8

    def __post_init__(self) -> None:
        end = max(addr + n for addr, n, *_ in MAP)
        if self.words < end:
            raise ValueError(f"words: the DPM map needs at least {end}, got {self.words}")
        if self.semaphores < N_SEMAPHORES:
            raise ValueError(f"semaphores: the DPM map needs at least {N_SEMAPHORES}, "
                             f"got {self.semaphores}")
        for name in ("sp_access_ns", "pc_access_ns"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name}: must be >= 0, got {getattr(self, name)}")


class DualPortMemory:
    """The memory itself; `port(name, access_ns)` gives each board its side."""

    def __init__(self, cfg: DpmConfig, now: Callable[[], int]) -> None:
        self.cfg = cfg
        self._now = now
        self._words = cfg.words
        # Per word: list of (commit_time_ns, value), oldest first, pruned as time passes.
        self._hist: list[list[tuple[int, int]]] = [[(0, 0)] for _ in range(cfg.words)]
        # Per semaphore: (owner port name or None, acquired at, released at or None)
        self._sem: list[tuple[str | None, int, int | None]] = [(None, 0, 0)] * cfg.semaphores
        # Register fault points: (port, addr, value, t_ns) -> value seen by the reader.
        self.faults: list[Callable[[str, int, int, int], int]] = []
        # Fault point: semaphores whose register reads "taken" to every requester.
        self.stuck_semaphores: set[int] = set()

    def port(self, name: str, access_ns: int) -> DpmPort:
        return DpmPort(self, name, access_ns)

    # -- word access at explicit instants (used by ports) ---------------------------------
    def _read_word(self, port: str, addr: int, t_ns: int) -> int:
        h = self._hist[addr]
        if h[-1][0] <= t_ns:
            value = h[-1][1]
        else:
            value = 0
            for t_commit, v in h:
                if t_commit > t_ns:
                    break
                value = v
        for f in self.faults:
            value = f(port, addr, value, t_ns) & 0xFFFF
        return value

    def peek(self, addr: int, n: int = 1) -> list[int]:
        """Words as committed now (for probes and tests; no port time is used)."""
        t = self._now()
        return [self._read_word("peek", a, t) for a in range(addr, addr + n)]

    # -- semaphores ----------------------------------------------------------------------------
    def _sem_request(self, port: str, sem: int, t_ns: int) -> bool:
        if self.stuck_semaphores and sem in self.stuck_semaphores:
            return False
        owner, t_acq, t_rel = self._sem[sem]
        if owner is not None and owner != port and (t_rel is None or t_ns < t_rel):
            return False
        if owner != port or t_rel is not None:
            self._sem[sem] = (port, t_ns, None)
        return True

    def _sem_release(self, port: str, sem: int, t_ns: int) -> None:
        owner, t_acq, t_rel = self._sem[sem]
        if owner == port and t_rel is None:
            self._sem[sem] = (port, t_acq, t_ns)


class DpmPort:
    """One side of the memory.  Accesses are serialised on the port, each `access_ns` long."""

    __slots__ = ("_mem", "name", "access_ns", "_busy_until", "accesses")

    def __init__(self, mem: DualPortMemory, name: str, access_ns: int) -> None:
        self._mem = mem
        self.name = name
        self.access_ns = access_ns
        self._busy_until = 0
        self.accesses = 0

    def _next_slot(self) -> int:
        start = self._mem._now()
        if start < self._busy_until:
            start = self._busy_until
        self._busy_until = start + self.access_ns
        self.accesses += 1
        return self._busy_until

    def _check(self, addr: int, n: int) -> None:
        if addr < 0 or addr + n > self._mem.cfg.words:
            raise IndexError(f"DPM access {addr:#x}+{n} outside 0..{self._mem.cfg.words:#x}")

    def read(self, addr: int, n: int) -> list[int]:
        self._check(addr, n)
        mem = self._mem
        now = mem._now()
        t = self._busy_until
        if t < now:
            t = now
        step = self.access_ns
        out = []
        if mem.faults:
            for a in range(addr, addr + n):
                t += step
                out.append(mem._read_word(self.name, a, t))
        else:
            # _read_word without fault points, inlined (the PC's and SP's block reads)
            hist = mem._hist
            for a in range(addr, addr + n):
                t += step
                h = hist[a]
                last = h[-1]
                if last[0] <= t:
                    out.append(last[1])
                else:
                    value = 0
                    for t_commit, v in h:
                        if t_commit > t:
                            break
                        value = v
                    out.append(value)
        self._busy_until = t
        self.accesses += n
        return out

    def write(self, addr: int, words: list[int]) -> None:
        # The hot path of the SP's 1 kHz publication: inlined range check and history update.
        n = len(words)
        mem = self._mem
        if addr < 0 or addr + n > mem._words:
            self._check(addr, n)
        now = mem._now()
        hist = mem._hist
        t = self._busy_until
        if t < now:
            t = now
        step = self.access_ns
        a = addr
        for w in words:
            t += step
            h = hist[a]
            last = h[-1]
            if last[0] <= now:  # older values are invisible to every future access
                hist[a] = [last, (t, w & 0xFFFF)]
            else:  # a write still pending (maybe the other port's): keep history time-ordered
                insort(h, (t, w & 0xFFFF))
            a += 1
        self._busy_until = t
        self.accesses += n

    def sem_request(self, sem: int) -> bool:
        return self._mem._sem_request(self.name, sem, self._next_slot())

    def sem_release(self, sem: int) -> None:
        self._mem._sem_release(self.name, sem, self._next_slot())

    @property
    def busy_until_ns(self) -> int:
        return self._busy_until
