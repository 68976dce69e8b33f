"""Dual-port memory with per-port access time and hardware semaphores.

Each port (the Safety Processor's and the PC's) performs word accesses one after another,
each taking that port's access time.  A firmware handler runs in zero simulated time, but the
words it writes become visible only at the instants their accesses complete, and the words it reads
are taken at the instants their accesses complete.  So a reader whose block read overlaps a
writer's block write sees some old and some new words (a torn block) unless both sides hold
the semaphore, exactly as on the real part.  No SimPy events are needed: every word keeps the
short history of its recent writes with their commit times (`_Word`).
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


class _Word:
    """One word's recent writes, oldest first, as (commit_time_ns, value) pairs.

    The common case is two entries, held in native fields without allocating: (t0, v0), the
    value the last write replaces, and (t1, v1), the last write.  While a write is still
    pending when another one arrives (possibly from the other port), `hist` holds the whole
    time-ordered history instead (the fields are then unused) until a write finds the
    newest entry committed again.  Before any write the word reads 0, as both entries say.
    """

    __slots__ = ("t0", "v0", "t1", "v1", "hist")

    def __init__(self) -> None:
        self.t0 = 0
        self.v0 = 0
        self.t1 = 0
        self.v1 = 0
        self.hist: list[tuple[int, int]] | None = None

    def value_at(self, t_ns: int) -> int:
        """The value as committed at t_ns (0 before the oldest entry kept)."""
        h = self.hist
        if h is None:
            if self.t1 <= t_ns:
                return self.v1
            return self.v0 if self.t0 <= t_ns else 0
        if h[-1][0] <= t_ns:
            return h[-1][1]
        value = 0
        for t_commit, v in h:
            if t_commit > t_ns:
                break
            value = v
        return value

    def write(self, t_ns: int, value: int, now_ns: int) -> None:
        """Add a write committing `value` at t_ns, as seen from now_ns (<= t_ns)."""
        h = self.hist
        if h is None:
            if self.t1 <= now_ns:  # older values are invisible to every future access
                self.t0 = self.t1
                self.v0 = self.v1
                self.t1 = t_ns
                self.v1 = value
                return
            # A write still pending (maybe the other port's): keep the history time-ordered.
            self.hist = h = [(self.t0, self.v0), (self.t1, self.v1)]
            insort(h, (t_ns, value))
        elif h[-1][0] <= now_ns:  # back to the two-entry case
            self.t0, self.v0 = h[-1]
            self.t1 = t_ns
            self.v1 = value
            self.hist = None
        else:
            insort(h, (t_ns, value))


class _Semaphore:
    """One hardware semaphore: its last owner (None before any grant), whether that owner
    still holds it, and when it released it last (a release takes effect at that instant)."""

    __slots__ = ("owner", "held", "released_ns")

    def __init__(self) -> None:
        self.owner: str | None = None
        self.held = False
        self.released_ns = 0


class DualPortMemory:
    """The memory itself; `port(name, access_ns)` gives each board its side."""

    def __init__(self, cfg: DpmConfig, now: Callable[[], int]) -> None:
        self.cfg = cfg
        self._now = now
        self._words: list[_Word] = [_Word() for _ in range(cfg.words)]
        self._sems: list[_Semaphore] = [_Semaphore() for _ in range(cfg.semaphores)]
        # Register fault points: (port, addr, value, t_ns) -> value seen by the reader.
        self.faults: list[Callable[[str, int, int, int], int]] = []
        # Fault point: semaphores whose register reads "taken" to every requester.
        self.stuck_semaphores: set[int] = set()

    def port(self, name: str, access_ns: int) -> DpmPort:
        return DpmPort(self, name, access_ns)

    # -- word access at explicit instants (used by ports) ---------------------------------
    def _read_word(self, port: str, addr: int, t_ns: int) -> int:
        """The value of addr as committed at t_ns, as the register fault points let port see it."""
        value = self._words[addr].value_at(t_ns)
        if self.faults:
            for f in self.faults:
                value = f(port, addr, value, t_ns) & 0xFFFF
        return value

    def _read_block(self, port: str, addr: int, n: int, t_ns: int, step_ns: int) -> list[int]:
        """Words addr..addr+n-1, word i read at t_ns + (i + 1) step_ns."""
        return [self._read_word(port, addr + i, t_ns + (i + 1) * step_ns) for i in range(n)]

    def _write_block(self, addr: int, words: list[int], t_ns: int, step_ns: int,
                     now_ns: int) -> None:
        """Commit words from addr on, word i at t_ns + (i + 1) step_ns, as seen from now_ns."""
        store = self._words
        t = t_ns
        for i in range(len(words)):
            t += step_ns
            store[addr + i].write(t, words[i] & 0xFFFF, now_ns)

    def peek(self, addr: int, n: int = 1) -> list[int]:
        """Words as committed now (for probes and tests; no port time is used)."""
        t = self._now()
        return [self._read_word("peek", a, t) for a in range(addr, addr + n)]

    # -- semaphores ----------------------------------------------------------------------------
    def _sem_request(self, port: str, sem: int, t_ns: int) -> bool:
        if self.stuck_semaphores and sem in self.stuck_semaphores:
            return False
        s = self._sems[sem]
        owner = s.owner
        if owner is not None and owner != port and (s.held or t_ns < s.released_ns):
            return False
        if owner != port or not s.held:
            s.owner = port
            s.held = True
        return True

    def _sem_release(self, port: str, sem: int, t_ns: int) -> None:
        s = self._sems[sem]
        if s.owner == port and s.held:
            s.held = False
            s.released_ns = t_ns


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
        """Block read of n words from addr, one access after another (see the module)."""
        self._check(addr, n)
        mem = self._mem
        t = mem._now()
        if t < self._busy_until:
            t = self._busy_until
        out = mem._read_block(self.name, addr, n, t, self.access_ns)
        self._busy_until = t + n * self.access_ns
        self.accesses += n
        return out

    def write(self, addr: int, words: list[int]) -> None:
        """Block write of words at addr, one access after another (see the module)."""
        n = len(words)
        self._check(addr, n)
        mem = self._mem
        now = mem._now()
        t = now if now > self._busy_until else self._busy_until
        mem._write_block(addr, words, t, self.access_ns, now)
        self._busy_until = t + n * self.access_ns
        self.accesses += n

    def sem_request(self, sem: int) -> bool:
        return self._mem._sem_request(self.name, sem, self._next_slot())

    def sem_release(self, sem: int) -> None:
        self._mem._sem_release(self.name, sem, self._next_slot())

    @property
    def busy_until_ns(self) -> int:
        return self._busy_until
