"""Industrial PC firmware: the 18.2 ms real-time loop behind `hal.PcHal`.

Handlers
    on_reset()               boot-up heartbeat, NMT master waits for the nodes' boot-ups
    on_tick()                RT tick: SYNC first, force block from the DPM, NMT master and
                             heartbeat consumer, pendant, supervisor, active verb, set-points
                             for the next tick (ACCn_SETPOINT x3), ACCn_CONTROL on change,
                             PC heartbeat word, probes
    on_frame(can_id, data)   ACCn_POSITION, ACCn_STATUS, EMCY, heartbeats, SP_STATUS

Supervisor states: 'boot' (until NMT start), 'idle' (servo off), 'servo' (servo on, holding
or running a verb), 'paused' (force pause: motion kept for recovery, queue flushed, cutter off,
automatic back-off, then waits for the operator's Recover or ClearPause: firmware.recovery),
'fault' (EMCY, lost node, stale force data, ACC fault bits, IK failure: amplifiers off, queue
flushed, waits for FaultReset).
"""

from __future__ import annotations

from collections import deque

from firmware import canmatrix as cm
from firmware import dpm_map as dm
from firmware import kinematics as kin
from firmware import verbtable  # noqa: F401  (registers every verb module's verbs)
from firmware.canopen import NmtMaster, NmtSlave
from firmware.commands import Command
from firmware.forcemodel import ZERO6, ForceModel
from firmware.memory import PcMemory
from firmware.objdict import pc_dictionary
from firmware.pc_config import PcConfig
from firmware.pc_force import PcForceInput, force_word
from firmware.recovery import Recovery
from firmware.verbs import VERBS, Verb

STATE_CODES = {"boot": 0, "idle": 1, "servo": 2, "paused": 3, "fault": 4}
# Probe names of the commanded pose and joints, every tick
_POSE_PROBES = ("cmd_x", "cmd_y", "cmd_z", "cmd_yaw", "cmd_pitch")
_Q_CMD_PROBES = tuple(f"q_cmd.{name}" for name in cm.AXES)


def _runs_paused(c: Command) -> bool:
    """Whether a paused PC would take command `c` from its queue (an unknown verb stays too:
    its rejection comes when the queue reaches it)."""
    cls = VERBS.get(getattr(c, "verb", ""))
    return cls is None or "paused" in cls.states


class PcFirmware(PcForceInput):
    """The PC's RT program (also the `VerbContext` of firmware.verbs)."""

    def __init__(self, cfg: PcConfig, hal) -> None:  # hal: firmware.hal.PcHal
        self.cfg = cfg
        self.hal = hal
        self.dt_s = cfg.period_ns * 1e-9
        # Run-time configuration that survives a reset (the PC's disk): the kinematics that
        # calibration corrects, the force model that identification and tare replace, and
        # what the tactile verbs and the teach button recorded.
        self.kin: kin.KinematicParams = cfg.kin
        self.tool_name = cfg.tool_name
        self.tool_nominal_m: tuple[float, ...] = tuple(cfg.kin.tool_offset_m)
        self.force_model = ForceModel.from_config(cfg.force)
        self.memory = PcMemory()
        self.nmt = NmtSlave(cfg.node_id, hal, cfg.heartbeat_period_ns, self.on_reset,
                            pc_dictionary(cfg))
        self.master = NmtMaster(hal, tuple(cfg.acc_nodes) + (cfg.sp_node,),
                                cfg.boot_timeout_ns, cfg.consumer_timeout_ns)
        self._sp_codecs = {n: cm.message(f"{cm.NODE_NAMES[n]}_SETPOINT").codec
                           for n in cfg.acc_nodes}
        self._ctl_codecs = {n: cm.message(f"{cm.NODE_NAMES[n]}_CONTROL").codec
                            for n in cfg.acc_nodes}
        self._pos = {cm.TPDO_BASE[0] + n: (n, cm.message(f"{cm.NODE_NAMES[n]}_POSITION").codec)
                     for n in cfg.acc_nodes}
        self._st = {cm.TPDO_BASE[1] + n: (n, cm.message(f"{cm.NODE_NAMES[n]}_STATUS").codec)
                    for n in cfg.acc_nodes}
        self._emcy_codec = cm.message("ACC1_EMCY").codec  # same layout for every node
        self._sync_codec = cm.message("SYNC").codec
        # Where each joint sits on the ACCs, per node and channel: (axis index, or None for
        # the spindle; units per raw count, KIND_SCALE of the channel's kind)
        self._layout = {n: tuple((cm.AXES.index(a) if k != "rpm" else None, cm.KIND_SCALE[k])
                                 for a, k in cm.ACC_CHANNELS[n]) for n in cfg.acc_nodes}
        self._ctl_word_sent: int | None = None  # PC_CONTROL as last written (kept over resets)
        self._reset_state()

    def _reset_state(self) -> None:
        self.state = "boot"
        self.sync_counter = 0
        self.ticks = 0
        self.q_meas: tuple[float, ...] = (0.0,) * 5
        self.q_cmd: tuple[float, ...] = (0.0,) * 5
        self.q_next: tuple[float, ...] = (0.0,) * 5
        self.spindle_rpm = 0.0
        self.servo_on = False
        self.queue: deque[Command] = deque()
        self.verb: Verb | None = None
        self.acc_status: dict[int, tuple[int, ...]] = {}
        self.pos_seen: set[int] = set()
        self._pos_buf = [0.0] * 5
        self._enables: dict[int, tuple[bool, bool]] = {n: (False, False)
                                                       for n in self.cfg.acc_nodes}
        self._fault_reset_flag = False
        self._ctl_seq = {n: 0 for n in self.cfg.acc_nodes}
        self._ctl_sent: dict[int, tuple[int, int, int]] = {}
        self._ctl_mismatch = {n: 0 for n in self.cfg.acc_nodes}
        self._emcy_pending: list[tuple[int, int, int, int]] = []
        # DPM force data
        self.force_n: tuple[float, ...] = (0.0,) * 6
        self.force_mag_n = 0.0
        self.force_seq: int | None = None
        self.force_fresh = False  # a new good block was read this tick
        self.wrench_n: tuple[float, ...] = ZERO6  # compensated, sensor frame (N, N m)
        self.force_base_n: tuple[float, ...] = ZERO6  # compensated, base axes (N, N m)
        self.sp_status = 0
        self.stale_ticks = 0
        self.stale_count = 0
        self.torn_count = 0
        self.sem_busy_count = 0
        self._stale_reported = False
        self._pc_control = dm.CONTROL_PAUSE_CHECK if self.cfg.pause_check else 0
        self._clear_pause_pending = False
        self.pause_threshold_n = self.cfg.pause_threshold_n
        self.recovery = Recovery(self.cfg.recovery)
        self.last_refusal = ""  # why the last guarded request was refused
        self._pause_reported = False
        self._stop_reported = False

    # -- handlers ----------------------------------------------------------------------------
    def on_reset(self) -> None:
        self._reset_state()
        self.nmt.reset()
        self.master.reset()

    def on_tick(self) -> None:
        hal = self.hal
        if self.nmt.state == cm.STATE_BOOTUP:  # initialising after an NMT reset: silent
            self.nmt.tick()
            return
        # SYNC first: every node latches its inputs at this instant.  SYNC is allowed in
        # pre-operational and operational, not in stopped (CiA 301).
        self.sync_counter = self.sync_counter % 240 + 1
        if self.nmt.state != cm.STATE_STOPPED:
            hal.can_send(cm.SYNC_ID, self._sync_codec.pack(self.sync_counter))
        self.ticks += 1
        self._read_force()
        if self.master.tick():
            self._network_started()
        if self.state != "boot":
            self._poll_pendant()
            self._supervise()
            self._run_verb()
            self._send_outputs()
            hal.dpm_write(dm.PC_HEARTBEAT, [self.ticks & 0xFFFF])
        self.nmt.tick()

    def on_frame(self, can_id: int, data: bytes) -> None:
        if self.nmt.operational:
            self.nmt.sdo.pdo_image(can_id, data)  # PDO contents for SDO reads (no-op otherwise)
        if can_id in self._pos:
            node, codec = self._pos[can_id]
            raw = codec.unpack(bytes(data))
            for (idx, scale), r in zip(self._layout[node], raw, strict=True):
                if idx is not None:
                    self._pos_buf[idx] = r * scale
            self.pos_seen.add(node)
            self.q_meas = tuple(self._pos_buf)
        elif can_id in self._st:
            node, codec = self._st[can_id]
            self.acc_status[node] = codec.unpack(bytes(data))
        elif cm.EMCY_BASE < can_id <= cm.EMCY_BASE + 0x7F and len(data) == 8:
            code, reg, axis, detail = self._emcy_codec.unpack(bytes(data))
            node = can_id - cm.EMCY_BASE
            if code == 0:
                self.hal.report("emcy_reset", node=node)
            else:
                self.hal.report("emcy", node=node, name=cm.NODE_NAMES.get(node),
                                code=code, axis=axis, detail=detail)
                self._emcy_pending.append((node, code, axis, detail))
        elif not self.master.handle_frame(can_id, data):
            self.nmt.handle_frame(can_id, data)

    # -- VerbContext -------------------------------------------------------------------------
    def power_ok(self) -> bool:
        """Motor power rail live, as every ACC reports it (status bit 16)."""
        return (len(self.acc_status) == len(self.cfg.acc_nodes)
                and all(st[8] for st in self.acc_status.values()))

    def _axis_enabled(self) -> list[bool]:
        out = []
        for n in self.cfg.acc_nodes:
            st = self.acc_status.get(n)
            for ch, (idx, _scale) in enumerate(self._layout[n]):
                if idx is not None:
                    out.append(bool(st and st[4 * ch]))
        return out

    def all_enabled(self) -> bool:
        en = self._axis_enabled()
        return len(en) == 5 and all(en)

    def all_disabled(self) -> bool:
        return not any(self._axis_enabled())

    def set_servo(self, on: bool) -> None:
        """Enable / disable every channel.  Set-points restart from the measured position."""
        if on and not self.servo_on:
            self.q_cmd = self.q_next = self.q_meas
        self.servo_on = on
        if not on:
            self.spindle_rpm = 0.0
        for n in self.cfg.acc_nodes:
            self._enables[n] = (on, on)
        self.state = "servo" if on else ("idle" if self.state == "servo" else self.state)
        self.hal.report("servo", on=on)

    def fault_reset(self) -> None:
        self._fault_reset_flag = True
        for node in sorted(self.master.unexpected):  # the operator acknowledged: restart them
            self.master.restart(node, "fault_reset")
        self._emcy_pending.clear()
        self._stale_reported = False
        self._stop_reported = False
        if self.state == "fault":
            self.state = "idle"
        self.hal.report("fault_reset")

    # -- RT loop pieces ----------------------------------------------------------------------
    def _network_started(self) -> None:
        self.nmt.enter(cm.STATE_OPERATIONAL)
        self.state = "idle"
        self.hal.dpm_write(dm.PC_PAUSE_THRESHOLD, [
            force_word(self.cfg.pause_threshold_n), 0, self._pc_control, 0])

    def _poll_pendant(self) -> None:
        for _ in range(self.cfg.max_commands_per_tick):
            c = self.hal.pendant_poll()
            if c is None:
                break
            self.queue.append(c)

    def _enter_fault(self, reason: str, **details) -> None:
        if self.state == "fault":
            return
        self._abort_verb()
        self.servo_on = False
        self.spindle_rpm = 0.0
        for n in self.cfg.acc_nodes:
            self._enables[n] = (False, False)
        flushed = len(self.queue)
        self.queue.clear()
        self.state = "fault"
        self.hal.report("fault", reason=reason, flushed=flushed, **details)

    def _abort_verb(self) -> None:
        self.recovery.on_abort(self)  # a motion stopped by a fault or power loss stays known
        if self.verb is not None:
            self.verb.abort(self)
            self.hal.report("verb_abort", verb=self.verb.name)
            self.verb = None
        self.q_next = self.q_cmd

    def _supervise(self) -> None:
        if self._emcy_pending:
            node, code, axis, detail = self._emcy_pending[0]
            self._emcy_pending.clear()
            self._enter_fault("emcy", node=node, code=code, axis=axis)
        if self.master.lost:
            self._enter_fault("node_lost", nodes=sorted(self.master.lost))
        self._supervise_nmt()
        if self.stale_ticks >= self.cfg.stale_ticks_fault and not self._stale_reported:
            self._stale_reported = True
            self.hal.report("force_stale", ticks=self.stale_ticks)
            self._enter_fault("force_stale")
        for n, st in self.acc_status.items():
            if self.servo_on and (st[1] or st[2] or st[3] or st[5] or st[6] or st[7]):
                self._enter_fault("acc_fault_bits", node=n)
        if self.sp_status & dm.STATUS_STOP and not self._stop_reported:
            self._stop_reported = True
            self.hal.report("sp_stop")
        if self.servo_on and self.acc_status and not self.power_ok():
            self._abort_verb()
            self.hal.report("power_lost")
            self.set_servo(False)
        if (self.sp_status & dm.STATUS_PAUSE and self.state == "servo"
                and not self._pause_reported):
            self._pause_reported = True
            self.state = "paused"
            # All motion stops: a queued command that cannot run while paused is dropped, each
            # with its rejection on the console (a motion would wait in the queue for the servo
            # state and hold every command behind it, the operator's recovery too); those a
            # paused PC takes (ServoOff, ClearPause, Recover, ...) stay queued.
            kept: deque[Command] = deque()
            dropped: list[Command] = []
            for c in self.queue:
                (kept if _runs_paused(c) else dropped).append(c)
            self.queue = kept
            self.hal.report("pause", force_n=self.force_mag_n, flushed=len(dropped))
            for c in dropped:
                self._reject(c, "paused")
            self.recovery.on_pause(self)  # keeps the motion, cutter off, starts the back-off

    def _supervise_nmt(self) -> None:
        """Nodes another master reset or stopped, and the PC's own NMT state (docs/canopen.md).

        With the servo on, any of them is a fault (axes that cannot be commanded).  A rebooted
        node is then started again at once (servo off by now: harmless); a node stopped or
        put pre-operational from outside stays so until the operator's FaultReset."""
        if self.servo_on and not self.nmt.operational:
            self._enter_fault("nmt_not_operational", state=self.nmt.state)
        for node, state in sorted(self.master.unexpected.items()):
            if self.servo_on:
                self._enter_fault("node_reboot" if state == cm.STATE_BOOTUP
                                  else "node_not_operational", node=node)
            if state == cm.STATE_BOOTUP:
                self.master.restart(node, "rebooted")

    def _reject(self, c: Command, reason: str) -> None:
        """The console's refusal of command `c` (`command_rejected`)."""
        self.hal.report("command_rejected", command=type(c).__name__, reason=reason)

    def _run_verb(self) -> None:
        hal = self.hal
        self.q_next = self.q_cmd if self.servo_on else self.q_meas
        if self.verb is None and self.queue:
            c = self.queue[0]
            cls = VERBS.get(getattr(c, "verb", ""))
            if cls is None:
                self.queue.popleft()
                self._reject(c, "no such verb")
            elif self.state == "paused" and not _runs_paused(c):
                # typed after the pause: waiting for the servo state would hold the operator's
                # ClearPause or Recover behind it
                self.queue.popleft()
                self._reject(c, "paused")
            elif self.state in cls.states:
                self.queue.popleft()
                v = cls(c)
                if cls.needs_servo and not self.servo_on:
                    self._reject(c, "servo off")
                elif v.start(self):
                    self.verb = v
                    hal.report("verb_start", verb=v.name, command=repr(c))
                else:
                    self._reject(c, v.reason)
        if self.verb is not None:
            v = self.verb
            done = v.step(self)
            if done:
                self.verb = None
                if v.ok:
                    hal.report("verb_done", verb=v.name)
                else:
                    hal.report("verb_failed", verb=v.name, reason=v.reason)
                    if v.moves:
                        self._enter_fault("verb_failed", verb=v.name)
                        self.q_next = self.q_cmd

    def _send_outputs(self) -> None:
        hal = self.hal
        q = self.q_next
        if self.servo_on:
            self.q_cmd = q
        else:
            self.q_cmd = self.q_meas
        seen = self.pos_seen
        for n in self.cfg.acc_nodes:
            if n not in seen:
                # Nothing is known of this node's axes yet: a set-point now could only be a
                # made-up position.  Its first ACCn_POSITION starts them (from q_meas).
                continue
            raw = [round((self.spindle_rpm if idx is None else q[idx]) / scale)
                   for idx, scale in self._layout[n]]
            self.nmt.pdo(cm.RPDO_BASE[0] + n, self._sp_codecs[n].pack(*raw))
        fr = 1 if self._fault_reset_flag else 0
        self._fault_reset_flag = False
        for n in self.cfg.acc_nodes:
            e0, e1 = self._enables[n]
            want = (int(e0), int(e1), fr)
            st = self.acc_status.get(n)
            resend = False
            if st is not None and self.power_ok() and not fr:
                if (bool(st[0]), bool(st[4])) != (e0, e1):
                    self._ctl_mismatch[n] += 1
                    resend = self._ctl_mismatch[n] % self.cfg.control_resend_ticks == 0
                else:
                    self._ctl_mismatch[n] = 0
            if want != self._ctl_sent.get(n) or resend:
                self._ctl_seq[n] = (self._ctl_seq[n] + 1) & 0xFF
                self.nmt.pdo(cm.RPDO_BASE[1] + n, self._ctl_codecs[n].pack(*want,
                                                                           self._ctl_seq[n]))
                self._ctl_sent[n] = want
        ctl = self._pc_control | (dm.CONTROL_CLEAR_PAUSE if self._clear_pause_pending else 0)
        self._clear_pause_pending = False
        if ctl != self._ctl_word_sent:
            hal.dpm_write(dm.PC_CONTROL, [ctl])
            self._ctl_word_sent = ctl
        if len(seen) < len(self.cfg.acc_nodes):
            return  # no commanded pose to show until every axis has been measured
        try:
            pose = kin.fk(q, self.kin)  # the five axes
        except (ValueError, OverflowError):
            return
        for name, v in zip(_POSE_PROBES, pose, strict=True):
            hal.probe(name, v)
        for name, v in zip(_Q_CMD_PROBES, q, strict=True):
            hal.probe(name, v)
        hal.probe("force_mag_n", self.force_mag_n)
        hal.probe("state", STATE_CODES[self.state])
