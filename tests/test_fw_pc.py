"""PC real-time loop against ideal echo ACCs, the real SP firmware and a fake DPM."""

from __future__ import annotations

import math
from collections.abc import Callable

import pytest
from fakehal import FakeBoardHal

from firmware import canmatrix as cm
from firmware import dpm_map as dm
from firmware import kinematics as kin
from firmware.commands import MoveJoint, MoveLinear, ServoOff, ServoOn
from firmware.pc import PcConfig, PcFirmware
from firmware.safety import SafetyConfig, SafetyFirmware

T = 18_200_000


class Dpm:
    def __init__(self) -> None:
        self.mem = [0] * dm.DPM_WORDS
        self.sem: str | None = None
        self.during_read = None  # callback run once in the middle of the PC's next read


class Port(FakeBoardHal):
    """One side of the fake DPM plus the rest of a board HAL (the clock is the world's)."""

    def __init__(self, dpm: Dpm, name: str, world) -> None:
        super().__init__()
        self.dpm, self.name, self.world = dpm, name, world
        self.pendant: list = []

    def now_ns(self) -> int:
        return self.world.t

    def dpm_read(self, addr: int, n: int) -> list[int]:
        out = []
        for i in range(n):
            if i == 8 and self.dpm.during_read is not None:
                cb, self.dpm.during_read = self.dpm.during_read, None
                cb()  # the other port writes while we are half way through
            out.append(self.dpm.mem[addr + i])
        return out

    def dpm_write(self, addr: int, words: list[int]) -> None:
        self.dpm.mem[addr:addr + len(words)] = list(words)

    def dpm_sem_request(self, sem: int) -> bool:
        if self.dpm.sem in (None, self.name):
            self.dpm.sem = self.name
            return True
        return False

    def dpm_sem_release(self, sem: int) -> None:
        if self.dpm.sem == self.name:
            self.dpm.sem = None

    # SafetyHal extras
    def read_redundant_encoder(self, axis: int) -> int:
        q = self.world.q_actual[axis]
        return round(q * self.world.sp_cfg.redundant_counts_per_unit[axis])

    def set_relay_permit(self, on: bool) -> None:
        self.world.permit = on

    def power_sensed(self) -> bool:
        return self.world.power

    def pendant_poll(self):
        return self.pendant.pop(0) if self.pendant else None


class World:
    def __init__(self, pc_cfg: PcConfig | None = None, q0=(0.3, 1.2, -0.1, 0.0, 0.1)) -> None:
        self.t = 0
        self.power = False
        self.permit = False
        self.sp_running = True
        # The A/D reading of each SP sample (test_fw_recovery's Wall replaces it: a compiled
        # SafetyFirmware's on_sample cannot be replaced on the instance).
        self.sp_counts: Callable[[], tuple[int, ...]] = lambda: (0, 0, 0, 0, 0, 0)
        # The NMT state each ideal ACC's heartbeat reports, operational unless a test sets it
        # (test_fw_pc_nmt; a compiled PcFirmware's on_frame cannot be wrapped on the instance).
        self.heartbeat_state: dict[int, int] = {}
        self.q_actual = list(q0)
        self.sp_cfg = SafetyConfig()
        self.dpm = Dpm()
        self.pc_hal = Port(self.dpm, "pc", self)
        self.sp_hal = Port(self.dpm, "sp", self)
        self.pc = PcFirmware(pc_cfg or PcConfig(), self.pc_hal)
        self.sp = SafetyFirmware(self.sp_cfg, self.sp_hal)
        self.enables = {n: (0, 0) for n in (1, 2, 3)}
        self.setpoints_log: list[tuple[float, ...]] = []
        self.reporting = {1, 2, 3}  # ACCs whose POSITION / STATUS reach the PC
        self.sp.on_reset()
        self.pc.on_reset()

    def boot_nodes(self) -> None:
        for n in (1, 2, 3):
            self.pc.on_frame(0x700 + n, b"\x00")
        for i, d in self.sp_hal.sent:
            self.pc.on_frame(i, d)
        self.sp_hal.sent.clear()

    def acc_reply(self) -> None:
        """Ideal ACCs: at SYNC report q_actual, which then jumps to the received set-point."""
        for n in sorted(self.reporting):
            (a0, k0), (a1, k1) = cm.ACC_CHANNELS[n]
            i0 = cm.AXES.index(a0)
            raw = [round(self.q_actual[i0] / cm.KIND_SCALE[k0]),
                   0 if k1 == "rpm" else round(self.q_actual[cm.AXES.index(a1)] /
                                               cm.KIND_SCALE[k1])]
            m = cm.message(f"ACC{n}_POSITION")
            self.pc.on_frame(m.frame_id, m.codec.pack(*raw))
            e0, e1 = self.enables[n]
            on0, on1 = int(e0 and self.power), int(e1 and self.power)
            st = cm.message(f"ACC{n}_STATUS")
            self.pc.on_frame(st.frame_id, st.codec.pack(on0, 0, 0, 0, on1, 0, 0, 0,
                                                        int(self.power), 0, 0))

    def tick(self) -> list[int]:
        for _ in range(18):
            self.t += 1_000_000
            if self.sp_running:
                self.sp.on_sample(self.sp_counts())
        self.t = (self.t // T + 1) * T
        for i, d in self.sp_hal.sent:  # SP heartbeats, EMCY
            self.pc.on_frame(i, d)
        self.sp_hal.sent.clear()
        for n in (1, 2, 3):
            self.pc.on_frame(0x700 + n,
                             bytes([self.heartbeat_state.get(n, cm.STATE_OPERATIONAL)]))
        self.pc_hal.sent.clear()
        self.pc.on_tick()
        ids = [i for i, _ in self.pc_hal.sent]
        if ids and ids[0] == cm.SYNC_ID:
            self.acc_reply()
        sp_ids = {cm.RPDO_BASE[0] + n: n for n in (1, 2, 3)}
        q_new = list(self.q_actual)
        for i, d in self.pc_hal.sent:
            if i in sp_ids and self.power:
                n = sp_ids[i]
                raw = cm.message(f"ACC{n}_SETPOINT").codec.unpack(d)
                for (a, k), r in zip(cm.ACC_CHANNELS[n], raw, strict=True):
                    if k != "rpm" and any(self.enables[n]):
                        q_new[cm.AXES.index(a)] = r * cm.KIND_SCALE[k]
            if i - cm.RPDO_BASE[1] in (1, 2, 3):
                e0, e1, _fr, _seq = cm.message(f"ACC{i - 0x300}_CONTROL").codec.unpack(d)
                self.enables[i - 0x300] = (e0, e1)
        self.q_actual = q_new
        self.setpoints_log.append(tuple(q_new))
        return ids

    def kinds(self) -> list[str]:
        return [k for k, _ in self.pc_hal.reports]


def test_nmt_start_after_bootups_then_sync_then_setpoints() -> None:
    w = World()
    ids = w.tick()
    assert ids == [cm.SYNC_ID]  # no set-points before the network is started
    w.boot_nodes()
    ids = w.tick()
    assert ids[0] == cm.SYNC_ID and ids[1] == cm.NMT_ID
    assert w.pc_hal.sent[1][1] == bytes([cm.NMT_START, 0])
    assert "nmt_start" in w.kinds()
    assert ids[2:5] == [0x201, 0x202, 0x203]  # set-points for the next tick after SYNC
    assert ids[5:8] == [0x301, 0x302, 0x303]  # first CONTROL (all disabled)
    counters = []
    for _ in range(300):
        ids = w.tick()
        assert ids[0] == cm.SYNC_ID and ids[1:4] == [0x201, 0x202, 0x203]
        assert 0x301 not in ids  # CONTROL only on change
        counters.append(w.pc_hal.sent[0][1][0])
    assert set(counters) == set(range(1, 241))
    assert w.dpm.mem[dm.PC_PAUSE_THRESHOLD] == round(44.5 / 0.01)
    assert w.dpm.mem[dm.PC_CONTROL] & dm.CONTROL_PAUSE_CHECK


def _ready(w: World) -> None:
    w.boot_nodes()
    w.tick()
    w.tick()


def test_servo_on_waits_for_power_and_moves_follow_plans() -> None:
    w = World()
    _ready(w)
    q0 = tuple(w.q_actual)
    w.pc_hal.pendant += [ServoOn(), MoveJoint((0.5, 1.0, -0.12, 0.2, 0.0), 0.5)]
    for _ in range(20):
        w.tick()
    assert w.pc.state == "idle" and not w.pc.servo_on  # no power yet: the PC cannot make it
    assert tuple(w.q_actual) == q0
    w.power = True  # operator presses the button
    for _ in range(5):
        w.tick()
    assert w.pc.servo_on and "servo" in w.kinds()
    for _ in range(400):
        w.tick()
        if w.pc.verb is None and not w.pc.queue:
            break
    assert w.q_actual == pytest.approx([0.5, 1.0, -0.12, 0.2, 0.0], abs=1e-6)
    assert w.kinds().count("verb_done") == 2
    # Cartesian line: every set-point's tool point on the segment
    p0 = kin.fk(tuple(w.q_actual), w.pc.cfg.kin)
    goal = (p0[0] + 0.04, p0[1] - 0.03, p0[2] + 0.01, p0[3] + 0.1, p0[4])
    w.setpoints_log.clear()
    w.pc_hal.pendant += [MoveLinear(goal, 0.02), ServoOff()]
    for _ in range(400):
        w.tick()
        if w.pc.verb is None and not w.pc.queue:
            break
    d = [g - s for g, s in zip(goal[:3], p0[:3], strict=False)]
    L = math.sqrt(sum(x * x for x in d))
    for q in w.setpoints_log:
        p = kin.fk(q, w.pc.cfg.kin)
        v = [a - b for a, b in zip(p[:3], p0[:3], strict=False)]
        along = sum(a * b for a, b in zip(v, d, strict=False)) / L
        off = math.sqrt(max(0.0, sum(x * x for x in v) - along * along))
        assert off < 1e-6 and -1e-6 <= along <= L + 1e-6  # bus fixed point: 1 urad, 0.1 um
    assert kin.fk(tuple(w.q_actual), w.pc.cfg.kin) == pytest.approx(goal, abs=2e-6)
    assert not w.pc.servo_on and w.enables == {1: (0, 0), 2: (0, 0), 3: (0, 0)}
    assert w.pc_hal.probes["cmd_x"] == pytest.approx(goal[0], abs=2e-6)


def test_unreachable_line_is_rejected() -> None:
    w = World()
    _ready(w)
    w.power = True
    w.pc_hal.pendant += [ServoOn(), MoveLinear((2.0, 0.0, -0.1, 0.0, 0.0), 0.02)]
    for _ in range(10):
        w.tick()
    assert "command_rejected" in w.kinds() and w.pc.state == "servo"


def test_stale_force_block_is_a_fault() -> None:
    w = World()
    _ready(w)
    w.power = True
    w.pc_hal.pendant.append(ServoOn())
    for _ in range(5):
        w.tick()
    assert w.pc.servo_on
    w.sp_running = False
    for _ in range(4):
        w.tick()
    assert "force_stale" in w.kinds() and w.pc.state == "fault" and not w.pc.servo_on


@pytest.mark.parametrize("use_semaphore", [True, False])
def test_torn_reads_only_without_semaphore(use_semaphore: bool) -> None:
    w = World(PcConfig(use_semaphore=use_semaphore))
    _ready(w)
    for _ in range(50):
        # the SP's A/D interrupt fires while the PC is half way through its block read
        w.dpm.during_read = lambda: w.sp.on_sample((0, 0, 100, 0, 0, 0))
        w.tick()
    if use_semaphore:
        assert w.pc.torn_count == 0 and w.sp.sem_busy == 50
    else:
        assert w.pc.torn_count == 50 and "torn_read" in w.kinds()
    assert w.pc.force_mag_n < 1.0  # a torn block is never used


def test_emcy_stops_motion() -> None:
    w = World()
    _ready(w)
    w.power = True
    w.pc_hal.pendant += [ServoOn(), MoveJoint((0.9, 0.8, -0.12, 0.2, 0.0), 0.5)]
    for _ in range(30):
        w.tick()
    assert w.pc.verb is not None
    m = cm.message("ACC1_EMCY")
    w.pc.on_frame(m.frame_id, m.codec.pack(0x8611, 0x81, 0, 20000))
    w.tick()
    assert w.pc.state == "fault" and w.pc.verb is None and not w.pc.servo_on
    assert "emcy" in w.kinds() and "verb_abort" in w.kinds()


def test_persistent_torn_block_is_stale_intermittent_is_not() -> None:
    w = World(PcConfig(use_semaphore=False))
    _ready(w)
    for k in range(20):  # every other read torn, the last one good
        if k % 2 == 0:
            w.dpm.during_read = lambda: w.sp.on_sample((0, 0, 100, 0, 0, 0))
        w.tick()
    assert w.pc.torn_count == 10 and "force_stale" not in w.kinds() and w.pc.state == "idle"
    n = w.pc.cfg.stale_ticks_fault
    for k in range(n):  # every read torn: the PC has no new good block
        w.dpm.during_read = lambda: w.sp.on_sample((0, 0, 100, 0, 0, 0))
        w.tick()
        assert ("force_stale" in w.kinds()) == (k == n - 1)
    assert w.pc.state == "fault"


def test_semaphore_never_granted_is_stale() -> None:
    w = World()
    _ready(w)
    w.dpm.sem = "stuck"  # a third party holds SEM_FORCE: neither port gets it
    n = w.pc.cfg.stale_ticks_fault
    for k in range(n):
        w.tick()
        assert ("force_stale" in w.kinds()) == (k == n - 1)
    assert w.pc.state == "fault" and w.pc.sem_busy_count == n


def _setpoints(w: World) -> dict[int, tuple[float, float]]:
    out = {}
    for i, d in w.pc_hal.sent:
        n = i - cm.RPDO_BASE[0]
        if n in (1, 2, 3):
            raw = cm.message(f"ACC{n}_SETPOINT").codec.unpack(d)
            out[n] = tuple(r * cm.KIND_SCALE[k] for (_a, k), r in
                           zip(cm.ACC_CHANNELS[n], raw, strict=True))
    return out


def test_setpoints_only_after_the_node_position_arrived() -> None:
    q0 = (0.3, 1.5708, 0.045, 0.2, 0.1)
    w = World(q0=q0)
    w.reporting = set()
    _ready(w)
    for _ in range(3):
        w.tick()
        assert _setpoints(w) == {}
        assert "cmd_x" not in w.pc_hal.probes
    w.reporting = {1}
    w.tick()  # ACC1 reports after this tick's SYNC
    assert _setpoints(w) == {}
    w.tick()
    assert _setpoints(w) == {1: pytest.approx((0.3, 1.5708), abs=1e-6)}
    assert "cmd_x" not in w.pc_hal.probes
    w.reporting = {1, 2, 3}
    w.tick()
    w.tick()
    sp = _setpoints(w)
    assert sp[1] == pytest.approx((0.3, 1.5708), abs=1e-6)
    assert sp[2] == pytest.approx((0.045, 0.2), abs=1e-6)
    assert sp[3] == pytest.approx((0.1, 0.0), abs=1e-6)  # pitch, spindle 0 rpm
    assert w.pc_hal.probes["q_cmd.theta2"] == pytest.approx(1.5708, abs=1e-6)
