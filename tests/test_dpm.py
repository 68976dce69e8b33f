"""Dual-port memory: per-port access time, torn blocks without the semaphore, none with it."""

import bisect
import itertools
import random

from emulator.dpm import DpmConfig, DualPortMemory

SP_NS, PC_NS = 1_000, 300
ACCESS = SP_NS


class Clock:
    def __init__(self) -> None:
        self.t = 0

    def __call__(self) -> int:
        return self.t


def make():
    clock = Clock()
    mem = DualPortMemory(DpmConfig(sp_access_ns=SP_NS, pc_access_ns=PC_NS), clock)
    return clock, mem, mem.port("SP", SP_NS), mem.port("PC", PC_NS)


def test_write_becomes_visible_word_by_word():
    clock, mem, sp, pc = make()
    sp.write(0x10, [1, 2, 3, 4])
    # Word i of the block commits at (i+1) * ACCESS after the write began.
    for i in range(4):
        assert mem._read_word("x", 0x10 + i, (i + 1) * ACCESS - 1) == 0
        assert mem._read_word("x", 0x10 + i, (i + 1) * ACCESS) == i + 1
    assert sp.busy_until_ns == 4 * ACCESS
    clock.t = 10_000
    assert pc.read(0x10, 4) == [1, 2, 3, 4]


def test_overlapping_read_without_semaphore_is_torn():
    n = 15
    t_write, t_read = 100_000, 101_500
    clock, mem, sp, pc = make()
    sp.write(0, [7] * n)
    # The SP begins a block write (slow per word); the PC's fast block copy starts 1.5 us later.
    clock.t = t_write
    sp.write(0, [8] * n)
    clock.t = t_read
    words = pc.read(0, n)
    assert set(words) == {7, 8}, words  # a torn block: some old, some new
    # Which words are new follows from the two ports' access instants, computed here directly.
    expected = [8 if t_read + (i + 1) * PC_NS >= t_write + (i + 1) * SP_NS else 7
                for i in range(n)]
    assert words == expected


def test_semaphore_excludes_the_other_port_until_released():
    clock, mem, sp, pc = make()
    clock.t = 1_000
    assert sp.sem_request(0)
    sp.write(0, list(range(1, 16)))
    sp.sem_release(0)  # effective at the end of the port's accesses
    release_at = sp.busy_until_ns
    clock.t = 1_000 + 3 * ACCESS  # during the block write
    assert not pc.sem_request(0)
    # Spinning on the semaphore costs port time; the grant comes once the SP has released.
    for spins in itertools.count(1):
        if pc.sem_request(0):
            break
        assert spins < 100
    assert pc.busy_until_ns >= release_at
    assert pc.read(0, 15) == list(range(1, 16))  # never torn under the semaphore
    pc.sem_release(0)


def test_semaphore_reads_are_never_torn_at_any_phase():
    for offset in range(0, 20 * ACCESS, ACCESS // 5):
        clock, mem, sp, pc = make()
        sp.write(0, [1] * 15)
        clock.t = 50_000
        assert sp.sem_request(0)
        sp.write(0, [2] * 15)
        sp.sem_release(0)
        clock.t = 50_000 + offset
        while not pc.sem_request(0):
            pass
        words = pc.read(0, 15)
        pc.sem_release(0)
        assert len(set(words)) == 1, (offset, words)


class _HistoryModel:
    """The word store as first written: per word the full list of (commit time, value),
    oldest first, cut to the last committed entry and the new one when a write finds no
    write pending.  `DualPortMemory` keeps the common case in fixed fields instead; it must
    read the same at every instant."""

    def __init__(self, words: int) -> None:
        self.hist = [[(0, 0)] for _ in range(words)]

    def write(self, addr: int, words: list[int], t: int, step: int, now: int) -> None:
        for a, w in enumerate(words, addr):
            t += step
            h = self.hist[a]
            if h[-1][0] <= now:
                self.hist[a] = [h[-1], (t, w & 0xFFFF)]
            else:
                bisect.insort(h, (t, w & 0xFFFF))

    def read(self, addr: int, t: int) -> int:
        value = 0
        for t_commit, v in self.hist[addr]:
            if t_commit > t:
                break
            value = v
        return value


def test_word_store_reads_as_the_full_history_at_every_instant():
    """Random overlapping block writes and reads from both ports (and a zero access time,
    where writes commit at the same instant): every port read, and every word at instants
    around now, equals what the full history gives."""
    for sp_ns, pc_ns in ((SP_NS, PC_NS), (0, PC_NS), (700, 0)):
        rng = random.Random(sp_ns * 7 + pc_ns)
        clock = Clock()
        mem = DualPortMemory(DpmConfig(sp_access_ns=sp_ns, pc_access_ns=pc_ns), clock)
        ports = {"SP": mem.port("SP", sp_ns), "PC": mem.port("PC", pc_ns)}
        model = _HistoryModel(16)
        for _ in range(3000):
            clock.t += rng.choice((0, 0, 100, 300, 1_000, 2_500, 10_000))
            port = ports[rng.choice(("SP", "PC"))]
            addr, n = rng.randrange(12), rng.randint(1, 4)
            if rng.random() < 0.5:
                words = [rng.randrange(-3, 70_000) for _ in range(n)]
                t = max(port.busy_until_ns, clock.t)
                model.write(addr, words, t, port.access_ns, clock.t)
                port.write(addr, words)
            else:
                t = max(port.busy_until_ns, clock.t)
                expected = [model.read(addr + i, t + (i + 1) * port.access_ns)
                            for i in range(n)]
                assert port.read(addr, n) == expected
            for a in range(16):
                for t in (clock.t - 1_500, clock.t, clock.t + 700, clock.t + 5_000):
                    assert mem._read_word("x", a, t) == model.read(a, t), (a, t)
