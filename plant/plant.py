"""The plant: 5-axis SCARA with compliant joints, force sensor, tools and contact environment.

Integration scheme (why it is fast and does not need a small step):

* The tool and sensor are light, so they are solved quasi-statically every step: the tool point
  sits where the end-effector's elastic force balances the contact forces (a few Newton
  iterations on a 3x3 system, exact in one iteration for flat contacts).  The arm therefore sees
  at most the series stiffness of the end-effector and the surface, however stiff the surface.
* The arm (motor shafts and output shafts joined by the joint compliance) is integrated with the
  semi-implicit (symplectic) Euler method at steps of at most `max_step_s`.  Viscous and Coulomb
  friction on the motor side are implicit (exact stick, no regularisation creep), so friction
  and brakes never limit the step either.
* Cutting is a dashpot in series with the tool compliance, integrated implicitly (3x3 solve).

Every hot path is plain Python floats: on 5-vectors numpy's call overhead exceeds the work.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from plant import kinematics
from plant.config import PITCH, SPINDLE, PlantConfig, Z
from plant.contact import Primitive
from plant.environment import Environment, build_default
from plant.sensors import rotation_xyz, tool_compliance_flange

_CUT_UPDATE_M = 5.0e-5     # re-evaluate burr engagement after this much burr travel
_CUT_LOOKAHEAD_M = 5.0e-4  # engagement is sampled on a shell this far outside the burr
_CLEAR_SAFETY_M = 1.0e-9   # rounding guard on the cached free-space clearance
_HOLD_RADIUS_M = 1.0e-11   # a converged contact solve is linearised within this radius
_HOLD_RADIUS2 = _HOLD_RADIUS_M * _HOLD_RADIUS_M
_NOISE_BLOCK = 512         # force-sensor noise drawn this many 6-samples at a time

_sin = math.sin
_cos = math.cos
_tuple_new = tuple.__new__
_NO_FREE = (0.0,) * 5 + (-1.0, 0.0, 0.0, 0.0, -1)  # no cached free-space cube (negative size)
# no cached candidate list: (centre, hold, environment version, candidates, cutting, slots)
_NO_CANDS = (0.0, 0.0, 0.0, -1.0, -1, [], False, [])


def _solve3(a00: float, a01: float, a02: float, a10: float, a11: float, a12: float,
            a20: float, a21: float, a22: float, b0: float, b1: float,
            b2: float) -> tuple[float, float, float]:
    """Solve a 3x3 linear system by Cramer's rule (scalars: cheaper than numpy here)."""
    m0 = a11 * a22 - a12 * a21
    m1 = a10 * a22 - a12 * a20
    m2 = a10 * a21 - a11 * a20
    inv = 1.0 / (a00 * m0 - a01 * m1 + a02 * m2)
    x0 = (b0 * m0 - a01 * (b1 * a22 - a12 * b2) + a02 * (b1 * a21 - a11 * b2)) * inv
    x1 = (a00 * (b1 * a22 - a12 * b2) - b0 * m1 + a02 * (a10 * b2 - b1 * a20)) * inv
    x2 = (a00 * (a11 * b2 - b1 * a21) - a01 * (a10 * b2 - b1 * a20) + b0 * m2) * inv
    return x0, x1, x2


@dataclass(frozen=True)
class ContactInfo:
    """One active contact: which surface, how deep, the force it puts on the tool."""

    key: str
    penetration_m: float
    normal: tuple[float, float, float]
    point_m: tuple[float, float, float]
    force_n: tuple[float, float, float]


@dataclass(frozen=True)
class Truth:
    """Ground truth for oracles and probes (never for firmware)."""

    t_s: float
    q: tuple[float, ...]                  # output-shaft positions (rad, m)
    qd: tuple[float, ...]
    motor_q: tuple[float, ...]            # motor positions, output units (q + joint deflection)
    motor_qd: tuple[float, ...]
    motor_angle_rad: tuple[float, ...]    # on the motor shafts
    motor_torque: tuple[float, ...]       # amplifier output, output-referred (N m, N)
    tip_m: tuple[float, float, float]     # true tool point (sphere centre), base frame
    tip_rigid_m: tuple[float, float, float]  # where it would be without end-effector deflection
    yaw_rad: float
    pitch_rad: float
    rotation: tuple[tuple[float, float, float], ...]
    tool: str
    contact_force_n: tuple[float, float, float]  # environment on the tool (contacts + cutting)
    hand_force_n: tuple[float, float, float]
    rig_force_n: tuple[float, float, float]
    contacts: tuple[ContactInfo, ...]
    pin_sockets_m: tuple[tuple[float, float, float], ...]  # mouth centre of each hex socket
    pin_seats_m: tuple[tuple[float, float, float], ...]    # seated ball-probe centre per pin
    removed_volume_m3: float
    spindle_rpm: float
    power: bool
    brakes: tuple[bool, ...]


class Probe(NamedTuple):
    """Cheap ground-truth sample (`Plant.probe()`), for oracles sampling at high rate."""

    tip_x_m: float               # true tool point (sphere centre), base frame, as Truth.tip_m
    tip_y_m: float
    tip_z_m: float
    yaw_rad: float               # q0 + q1 + q3
    pitch_rad: float             # q4
    contact_force_n: float       # magnitude of Truth.contact_force_n (contacts + cutting)
    q0: float                    # output-shaft positions (rad, m), as Truth.q
    q1: float
    q2: float
    q3: float
    q4: float
    power: bool                  # the amplifier power rail


class Plant:
    """Continuous-time physics with `advance_to(t_ns)`; inputs are zero-order held."""

    def __init__(self, cfg: PlantConfig, rng: np.random.Generator) -> None:
        self.cfg = cfg
        self.rng = rng
        e = cfg.errors
        self._l1 = cfg.geometry.l1_m + e.l1_m          # true geometry
        self._l2 = cfg.geometry.l2_m + e.l2_m
        self._joint_offset = tuple(e.joint_offsets)
        self._r_mount = rotation_xyz(*e.sensor_rotation_rad)
        self._mount_identity = not any(e.sensor_rotation_rad)
        sc = cfg.sensor
        self._s_gain = np.asarray(sc.volts_per_unit, dtype=float)
        self._s_off = np.asarray(sc.offset_v, dtype=float)
        self._s_noise = np.asarray(sc.noise_std_v, dtype=float)
        self._s_sat = sc.saturation_v
        self._s_gain_t = tuple(float(x) for x in sc.volts_per_unit)
        self._s_off_t = tuple(float(x) for x in sc.offset_v)
        self._s_noise_t = tuple(float(x) for x in sc.noise_std_v)
        js = cfg.joints
        self._k = [j.stiffness for j in js]
        self._c = [j.damping for j in js]
        self._bm = [j.reflected_motor_inertia for j in js]
        self._visc = [j.viscous_friction for j in js]
        self._coul = [j.coulomb_friction for j in js]
        self._brake = [j.brake_holding for j in js]
        self._lo = [j.lower_limit for j in js]
        self._hi = [j.upper_limit for j in js]
        self._kstop = [j.stop_stiffness or j.stiffness for j in js]
        self._cstop = [5.0 * j.damping for j in js]
        self._mcpu = [j.motor_counts_per_unit for j in js]
        self._ocpu = [j.output_counts_per_unit for j in js]
        self._trans = [j.transmission for j in js]
        # flat per-axis constants for the unrolled step: (k, c, Jm, visc) x 5
        self._jconst = tuple(x for j in range(5) for x in (self._k[j], self._c[j], self._bm[j],
                                                           self._visc[j]))
        self._stops = tuple(x for j in range(5) for x in (self._lo[j], self._hi[j]))
        self._amp_const = [(j.current_limit_a, j.amps_per_volt, j.torque_constant_nm_per_a,
                            j.transmission) for j in js[:5]]
        self._max_step_s = cfg.max_step_s
        self._beta = cfg.sensor.damping_time_s
        self._newton_tol2 = cfg.contact.newton_tol_m ** 2
        self._newton_iterations = cfg.contact.newton_iterations
        self._noise: list[float] = []
        self._noise_i = 0
        lk = cfg.links
        g = cfg.gravity_mps2
        self._m_z = js[Z].output_inertia
        self._w_z = js[Z].gravity_mass_kg * g
        self._j_roll = js[3].output_inertia
        self._j_pitch = js[PITCH].output_inertia
        self._w_pitch = lk.pitch_gravity_moment_kgm * g
        # SCARA inertia constants: M11 = a + 2 b c2, M12 = d + b c2, M22 = d; h = b s2
        self._ia = (lk.i1_kgm2 + lk.m1_kg * lk.lc1_m ** 2 + lk.i2_kgm2 + lk.m2_kg * lk.lc2_m ** 2
                    + lk.m2_kg * self._l1 ** 2)
        self._ib = lk.m2_kg * self._l1 * lk.lc2_m
        self._id = lk.i2_kgm2 + lk.m2_kg * lk.lc2_m ** 2
        # inputs
        self._volts = [0.0] * 6
        self._vraw = [0.0] * 6           # last requested volts (before clipping)
        self._enable = [False] * 6
        self._spin_target = 0.0
        self._power = False
        self._amp = [0.0] * 5
        self._fcap = [0.0] * 5
        # environment and tool
        self.env: Environment = build_default(cfg) if cfg.with_environment else Environment()
        self._tool_name = ""
        self.select_tool(cfg.initial_tool)
        # external inputs acting at the tool point
        self._hand_on = False
        self._hand_target = (0.0, 0.0, 0.0)
        self._hand_k = cfg.hand.stiffness_n_per_m
        self._hand_c = cfg.hand.damping_n_s_per_m
        self._hand_max = cfg.hand.max_force_n
        self._rig = (0.0, 0.0, 0.0)
        self._ext_on = False              # hand or rig force acting: never a free step
        self._pins_cache: tuple | None = None
        # spindle
        self._rpm = 0.0
        self._removed_m3 = 0.0
        self._t_ns = 0
        self.reset_state(cfg.initial_q)
        self._update_all_amps()

    # ------------------------------------------------------------------ state / tools
    def reset_state(self, q: tuple[float, ...] | list[float]) -> None:
        """Place the arm at rest at q, joints pre-loaded against gravity (static equilibrium)."""
        qs = [float(x) for x in q]
        xm = list(qs)
        # The joint springs carry the static loads: Z its weight, pitch the tool's pendulum.
        xm[Z] += self._w_z / self._k[Z]
        xm[PITCH] += self._w_pitch * math.sin(qs[PITCH]) / self._k[PITCH]
        # The state, one flat list: q (output shafts), v, motor positions, motor velocities.
        self._s = qs + [0.0] * 5 + xm + [0.0] * 5
        self._delta = (0.0, 0.0, 0.0)
        # Friction anchors per primitive: (normal, anchor point) of each stuck contact.  They are
        # matched to new contacts by normal direction, not by a label, so the two flanks of a
        # cone keep their own anchors when the ball crosses the axis.
        self._anchors: dict[str, list[tuple[float, float, float, tuple[float, float, float]]]] = {}
        self._contacts: list[tuple] = []
        self._fenv = (0.0, 0.0, 0.0)      # contacts + cutting, on the tool
        self._ftot = (0.0, 0.0, 0.0)      # everything through the sensor (+ hand, rig)
        self._fhand = (0.0, 0.0, 0.0)
        self._cut_node: tuple[float, float, float] | None = None
        self._cut_c = 0.0
        self._cut_spinning = False
        self._cut_eval_at = (1e9, 1e9, 1e9)
        self._cut_removed_at = (1e9, 1e9, 1e9)
        self._rcache_key = (1e9, 1e9)
        self._dirty = False               # a non-free step may have left contact state
        # cached free-space cube (centre, half-width, environment version); none yet
        self._free = _NO_FREE
        self._ccache = _NO_CANDS
        self._lin = None
        self._geom()

    def select_tool(self, name: str) -> None:
        """Mount a tool (ball_probe, cutter): sets the tool transform and its compliance."""
        tool = self.cfg.tool(name)
        self._tool = tool
        self._tool_name = name
        eo = self.cfg.errors.tool_offset_m
        self._toff = tuple(a + b for a, b in zip(tool.offset_m, eo, strict=True))
        # every constant the step needs, unpacked in one go
        self._sc = ((self._l1, self._l2, *self._toff, self._ia, self._ib, self._id, self._w_z,
                     self._m_z, self._j_roll, self._w_pitch, self._j_pitch)
                    + self._jconst + self._stops)
        self._radius = tool.radius_m
        self._cflange = tool_compliance_flange(tool, self.cfg.sensor,
                                               self.cfg.geometry.sensor_offset_m, self._toff)
        self._rcache_key = (1e9, 1e9)
        self._anchors = {}
        self._delta = (0.0, 0.0, 0.0)
        self._cut_node = None
        self._free = _NO_FREE
        self._ccache = _NO_CANDS
        self._lin = None
        self._dirty = True
        if hasattr(self, "_s"):
            self._geom()

    @property
    def _q(self) -> list[float]:
        return self._s[0:5]

    @property
    def _v(self) -> list[float]:
        return self._s[5:10]

    @property
    def _xm(self) -> list[float]:
        return self._s[10:15]

    @property
    def _vm(self) -> list[float]:
        return self._s[15:20]

    @property
    def tool(self) -> str:
        """Name of the mounted tool."""
        return self._tool_name

    # ------------------------------------------------------------------ inputs
    def set_amp_input(self, axis: int, volts: float) -> None:
        """Amplifier command of axis 0..4 (current mode) or 5 (spindle, velocity mode)."""
        v = float(volts)
        if v == self._vraw[axis]:
            return                        # zero-order hold: nothing changed
        self._vraw[axis] = v
        # clip to +-10 V (max/min written out: this runs at every DAC change)
        c = v if v < 10.0 else 10.0
        self._volts[axis] = c if c > -10.0 else -10.0
        if axis == SPINDLE:
            self._update_amp(axis)
            return
        # _update_amp for a joint axis, inlined (the brake capacity does not depend on volts)
        if self._power and self._enable[axis]:
            ilim, apv, kt, trans = self._amp_const[axis]
            amps = apv * self._volts[axis]
            amps = amps if amps < ilim else ilim
            amps = amps if amps > -ilim else -ilim
            self._amp[axis] = amps * kt / trans
        else:
            self._amp[axis] = 0.0

    def set_amp_enable(self, axis: int, on: bool) -> None:
        """Amplifier enable line; a disabled amplifier gives no current (and sets the brake)."""
        self._enable[axis] = bool(on)
        self._update_amp(axis)

    def set_power(self, on: bool) -> None:
        """Motor power rail (after the relay contacts)."""
        self._power = bool(on)
        self._update_all_amps()

    def power_rail(self) -> bool:
        """Is the amplifier power rail live."""
        return self._power

    def _update_all_amps(self) -> None:
        for axis in range(6):
            self._update_amp(axis)

    def _update_amp(self, axis: int) -> None:
        if axis == SPINDLE:
            target = 0.0
            if self._power and self._enable[SPINDLE]:
                sp_cfg = self.cfg.spindle
                target = max(-sp_cfg.max_rpm, min(sp_cfg.max_rpm,
                                                  self._volts[SPINDLE] * sp_cfg.rpm_per_volt))
            self._spin_target = target
            return
        live = self._power and self._enable[axis]
        if live:
            ilim, apv, kt, trans = self._amp_const[axis]
            amps = max(-ilim, min(ilim, apv * self._volts[axis]))
            self._amp[axis] = amps * kt / trans
        else:
            self._amp[axis] = 0.0
        # Fail-safe brake: released only while the axis is powered and enabled.
        self._fcap[axis] = self._coul[axis] + (0.0 if live else self._brake[axis])

    def set_hand(self, on: bool, target_m: tuple[float, float, float] | None = None,
                 stiffness_n_per_m: float | None = None,
                 damping_n_s_per_m: float | None = None) -> None:
        """Surgeon's hand: a spring-damper pulling the tool point towards target."""
        self._hand_on = bool(on)
        if target_m is not None:
            self._hand_target = tuple(float(c) for c in target_m)  # type: ignore[assignment]
        if stiffness_n_per_m is not None:
            self._hand_k = float(stiffness_n_per_m)
        if damping_n_s_per_m is not None:
            self._hand_c = float(damping_n_s_per_m)
        self._ext_on = self._hand_on or bool(self._rig[0] or self._rig[1] or self._rig[2])
        self._free = _NO_FREE

    def set_tool_force(self, force_n: tuple[float, float, float]) -> None:
        """Test rig: a constant force (base frame) on the tool point, e.g. a hung weight."""
        self._rig = tuple(float(c) for c in force_n)  # type: ignore[assignment]
        self._ext_on = self._hand_on or bool(self._rig[0] or self._rig[1] or self._rig[2])
        self._free = _NO_FREE

    def add_primitive(self, prim: Primitive, probe_only: bool = False) -> None:
        """An obstacle appears (or any primitive is added/replaced by name)."""
        self.env.add(prim, probe_only)

    def remove_primitive(self, name: str) -> None:
        """An obstacle is taken away."""
        self.env.remove(name)
        self._anchors = {k: v for k, v in self._anchors.items() if not k.startswith(name)}

    def set_bone_hardness_scale(self, scale: float) -> None:
        """Plant event "hard bone": multiply the bone's hardness field."""
        if self.env.bone is not None:
            self.env.bone.hardness_scale = float(scale)

    # ------------------------------------------------------------------ time
    @property
    def t_ns(self) -> int:
        """The plant's current time."""
        return self._t_ns

    def advance_to(self, t_ns: int) -> None:
        """Integrate from the current time to t_ns (no-op if equal; error if in the past)."""
        dt_ns = t_ns - self._t_ns
        if dt_ns <= 0:
            if dt_ns < 0:
                raise ValueError(f"advance_to({t_ns}) is before the plant time {self._t_ns}")
            return
        dt = dt_ns * 1e-9
        if dt <= self._max_step_s:
            # n below would be 1 (dt / max_step_s is in [5e-7, 1] for dt >= 1 ns)
            self._step(dt)
            self._t_ns = t_ns
            return
        n = math.ceil(dt / self._max_step_s - 1e-9)
        if n == 1:
            self._step(dt / n)
        else:
            h = dt / n
            step = self._step
            for _ in range(n):
                step(h)
        self._t_ns = t_ns

    # ------------------------------------------------------------------ sensors
    def motor_encoder_counts(self, axis: int) -> int:
        """Primary encoder (motor shaft), quantised to whole quadrature counts."""
        return math.floor((self._s[10 + axis] + self._joint_offset[axis]) * self._mcpu[axis])

    def output_encoder_counts(self, axis: int) -> int:
        """Redundant encoder (output shaft), quantised to whole quadrature counts."""
        return math.floor((self._s[axis] + self._joint_offset[axis]) * self._ocpu[axis])

    def sensor_wrench(self) -> tuple[float, ...]:
        """Noise-free wrench the tool exerts on the sensor, sensor frame (N, N m).

        Quasi-static tool: that is the external force on the tool plus its weight, with the
        moments of both about the sensor origin.
        """
        if self._stale:
            self._geom()
        g = self._g
        sf, cf, sp, cp = g[5], g[6], g[7], g[8]
        if self._mount_identity:
            # _rs() = R = kinematics.flange_rotation(phi, pitch), from the cached trig
            r00, r01, r02 = cf * cp, sf, -cf * sp
            r10, r11, r12 = sf * cp, -cf, -sf * sp
            r20, r21, r22 = -sp, 0.0, -cp
        else:
            (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = self._rs()
        tool = self._tool
        mt = tool.mass_kg
        fx, fy, fz = self._ftot
        wg = -mt * self.cfg.gravity_mps2
        so = self.cfg.geometry.sensor_offset_m
        w = self._w
        # sensor origin: W + R (0, 0, so); the sensor z axis is the flange z axis
        sx = w[0] - cf * sp * so
        sy = w[1] - sf * sp * so
        sz = w[2] - cp * so
        px, py, pz = self._tip
        lx, ly, lz = px - sx, py - sy, pz - sz
        # _com_lever(so), inlined (its z component is not needed: gravity is along z)
        c0, c1, c2 = tool.com_m
        c2 -= so
        cx = cf * cp * c0 + sf * c1 - cf * sp * c2
        cy = sf * cp * c0 - cf * c1 - sf * sp * c2
        mx = ly * fz - lz * fy + cy * wg
        my = lz * fx - lx * fz - cx * wg
        mz = lx * fy - ly * fx
        fz = fz + wg
        # components on the sensor axes (columns of Rs)
        return (r00 * fx + r10 * fy + r20 * fz, r01 * fx + r11 * fy + r21 * fz,
                r02 * fx + r12 * fy + r22 * fz, r00 * mx + r10 * my + r20 * mz,
                r01 * mx + r11 * my + r21 * mz, r02 * mx + r12 * my + r22 * mz)

    def _rs(self) -> tuple[tuple[float, float, float], ...]:
        """Sensor axes in the base frame: R @ Rmount."""
        r = self._R
        if self._mount_identity:
            return r
        rm = self._r_mount
        return tuple(tuple(r[i][0] * rm[0][j] + r[i][1] * rm[1][j] + r[i][2] * rm[2][j]
                           for j in range(3)) for i in range(3))

    def force_sensor_volts(self) -> tuple[float, ...]:
        """The six analog outputs: gain * load + offset + noise, clipped at saturation.

        A tuple of 6 floats (plain floats: cheaper than numpy on six numbers).  The noise is
        drawn from `rng` in blocks; the sequence of values is the same as drawing 6 per call.
        """
        w0, w1, w2, w3, w4, w5 = self.sensor_wrench()
        i = self._noise_i
        nz = self._noise
        if i >= len(nz):
            nz = self._noise = self.rng.standard_normal(6 * _NOISE_BLOCK).tolist()
            i = 0
        self._noise_i = i + 6
        g0, g1, g2, g3, g4, g5 = self._s_gain_t
        o0, o1, o2, o3, o4, o5 = self._s_off_t
        s0, s1, s2, s3, s4, s5 = self._s_noise_t
        x0 = w0 * g0 + o0 + nz[i] * s0
        x1 = w1 * g1 + o1 + nz[i + 1] * s1
        x2 = w2 * g2 + o2 + nz[i + 2] * s2
        x3 = w3 * g3 + o3 + nz[i + 3] * s3
        x4 = w4 * g4 + o4 + nz[i + 4] * s4
        x5 = w5 * g5 + o5 + nz[i + 5] * s5
        sat = self._s_sat
        nsat = -sat
        # clipped at saturation (unrolled: 1 kHz path)
        return (sat if x0 > sat else (nsat if x0 < nsat else x0),
                sat if x1 > sat else (nsat if x1 < nsat else x1),
                sat if x2 > sat else (nsat if x2 < nsat else x2),
                sat if x3 > sat else (nsat if x3 < nsat else x3),
                sat if x4 > sat else (nsat if x4 < nsat else x4),
                sat if x5 > sat else (nsat if x5 < nsat else x5))

    def spindle_rpm(self) -> float:
        """Spindle speed (for the spindle amplifier's tachometer output)."""
        return self._rpm

    # ------------------------------------------------------------------ truth
    def _pin_points(self) -> tuple[tuple, tuple]:
        """Pin socket mouths and seated-ball centres (cached until the environment changes)."""
        c = self._pins_cache
        ver = self.env.version
        if c is None or c[0] != ver:
            rb = self.cfg.tool("ball_probe").radius_m
            sockets = tuple(p.axis_point() for p in self.env.pins)
            seats = tuple((p.cx, p.cy, p.z0 + p.seat_height(rb)) for p in self.env.pins)
            c = self._pins_cache = (ver, sockets, seats)
        return c[1], c[2]

    def truth(self) -> Truth:
        """Snapshot of the true physical state."""
        if self._stale:
            self._geom()
        sockets, seats = self._pin_points()
        st = self._s
        q = tuple(st[0:5])
        xm = tuple(st[10:15])
        return Truth(
            t_s=self._t_ns * 1e-9, q=q, qd=tuple(st[5:10]),
            motor_q=xm, motor_qd=tuple(st[15:20]),
            motor_angle_rad=tuple(x / t for x, t in zip(xm, self._trans, strict=True)),
            motor_torque=tuple(self._amp), tip_m=self._tip, tip_rigid_m=self._p0,
            yaw_rad=q[0] + q[1] + q[3], pitch_rad=q[PITCH],
            rotation=self._R, tool=self._tool_name, contact_force_n=self._fenv,
            hand_force_n=self._fhand, rig_force_n=self._rig, contacts=tuple(
                ContactInfo(k, pen, (nx, ny, nz),
                            (cx - self._radius * nx, cy - self._radius * ny,
                             cz - self._radius * nz), (f * nx, f * ny, f * nz))
                for k, pen, nx, ny, nz, cx, cy, cz, f in self._contacts),
            pin_sockets_m=sockets, pin_seats_m=seats, removed_volume_m3=self._removed_m3,
            spindle_rpm=self._rpm, power=self._power,
            brakes=tuple(self._fcap[i] > self._coul[i] for i in range(5)))

    def probe(self) -> Probe:
        """Cheap subset of `truth()` for high-rate oracles: a `Probe` named tuple
        (tip_x_m, tip_y_m, tip_z_m, yaw_rad, pitch_rad, contact_force_n, q0..q4, power).

        Same values as truth().tip_m, .yaw_rad, .pitch_rad, |.contact_force_n|, .q, .power.
        """
        q0, q1, q2, q3, q4 = self._s[0:5]
        d0, d1, d2 = self._delta
        if self._stale:
            # only the tool point is needed: the rigid point plus the end-effector deflection
            s1, c1 = _sin(q0), _cos(q0)
            a12 = q0 + q1
            s12, c12 = _sin(a12), _cos(a12)
            phi = a12 + q3
            sf, cf = _sin(phi), _cos(phi)
            sp, cp = _sin(q4), _cos(q4)
            tx, ty, tz = self._toff
            tipx = self._l1 * c1 + self._l2 * c12 + (cf * cp * tx + sf * ty - cf * sp * tz) + d0
            tipy = self._l1 * s1 + self._l2 * s12 + (sf * cp * tx - cf * ty - sf * sp * tz) + d1
            tipz = q2 + (-sp * tx - cp * tz) + d2
        else:
            tipx, tipy, tipz = self._tip
        fx, fy, fz = self._fenv
        return _tuple_new(Probe, (tipx, tipy, tipz, q0 + q1 + q3, q4,
                                  math.sqrt(fx * fx + fy * fy + fz * fz),
                                  q0, q1, q2, q3, q4, self._power))

    def bone_swept(self) -> list[tuple[float, float, float, float]]:
        """Swept-sphere record of the cutter (x, y, z, radius), for overcut checks."""
        return list(self.env.bone.swept) if self.env.bone is not None else []

    # ------------------------------------------------------------------ physics
    def _geom(self) -> None:
        """Kinematics of the current state, cached for the sensors and truth (computed lazily
        after a step): trig of the joint angles, the lever R t, the rigid tool point and the
        true tip.  `_step` computes the same quantities itself, from the same formulas."""
        t1, t2, zq, roll, pitch = self._s[0:5]
        s1, c1 = math.sin(t1), math.cos(t1)
        a12 = t1 + t2
        s12, c12 = math.sin(a12), math.cos(a12)
        phi = a12 + roll
        sf, cf = math.sin(phi), math.cos(phi)
        sp, cp = math.sin(pitch), math.cos(pitch)
        tx, ty, tz = self._toff
        rtx = cf * cp * tx + sf * ty - cf * sp * tz
        rty = sf * cp * tx - cf * ty - sf * sp * tz
        rtz = -sp * tx - cp * tz
        wx = self._l1 * c1 + self._l2 * c12
        wy = self._l1 * s1 + self._l2 * s12
        self._g = (s1, c1, s12, c12, phi, sf, cf, sp, cp, rtx, rty, rtz)
        self._w = (wx, wy, zq)
        self._p0 = (wx + rtx, wy + rty, zq + rtz)
        d = self._delta
        self._tip = (wx + rtx + d[0], wy + rty + d[1], zq + rtz + d[2])
        self._stale = False

    @property
    def _R(self) -> tuple[tuple[float, float, float], ...]:
        if self._stale:
            self._geom()
        g = self._g
        return kinematics.flange_rotation(g[4], self._s[PITCH])

    def _compliance_base(self, phi: float, pitch: float) -> tuple[float, ...]:
        """End-effector compliance at the tool point in the base frame (cached by pose)."""
        key = self._rcache_key
        if abs(phi - key[0]) + abs(pitch - key[1]) < 1e-3:
            return self._cbase
        r = kinematics.flange_rotation(phi, pitch)
        cf = self._cflange
        rc = [[sum(r[i][k] * cf[k][j] for k in range(3)) for j in range(3)] for i in range(3)]
        cb = [[sum(rc[i][k] * r[j][k] for k in range(3)) for j in range(3)] for i in range(3)]
        self._cbase = (cb[0][0], cb[0][1], cb[0][2], cb[1][1], cb[1][2], cb[2][2])
        self._rcache_key = (phi, pitch)
        return self._cbase

    def _scan(self, p0x: float, p0y: float, p0z: float) -> tuple[list[Primitive], bool]:
        """Contact candidates and bone engagement at the rigid tool point; when there are none,
        cache the clearance cube within which the next steps can skip this query."""
        r = self._radius
        env = self.env
        cutter = self._tool.cutter
        self._lin = None
        cands, clear, hold = env.scan_hold(p0x, p0y, p0z, r, cutter)
        bone = env.bone
        cutting = False
        if cutter and bone is not None:
            bb = bone.bbox
            cutting = not (p0x + r + _CUT_LOOKAHEAD_M < bb[0]
                           or p0x - r - _CUT_LOOKAHEAD_M > bb[3]
                           or p0y + r + _CUT_LOOKAHEAD_M < bb[1]
                           or p0y - r - _CUT_LOOKAHEAD_M > bb[4]
                           or p0z + r + _CUT_LOOKAHEAD_M < bb[2]
                           or p0z - r - _CUT_LOOKAHEAD_M > bb[5])
            ra = r + _CUT_LOOKAHEAD_M
            if not cutting:
                gap = max(bb[0] - (p0x + ra), (p0x - ra) - bb[3], bb[1] - (p0y + ra),
                          (p0y - ra) - bb[4], bb[2] - (p0z + ra), (p0z - ra) - bb[5])
                if gap < clear:
                    clear = gap
            else:
                gap = min((p0x + ra) - bb[0], bb[3] - (p0x - ra), (p0y + ra) - bb[1],
                          bb[4] - (p0y - ra), (p0z + ra) - bb[2], bb[5] - (p0z - ra))
            if gap < hold:
                hold = gap
        if cands or cutting:
            # The candidate list (and cutting) hold while the rigid tool point stays within
            # `hold` of here (per coordinate); each candidate also gets a slot for the bound
            # below which it cannot touch (`_contact_forces` skips its query while it holds).
            self._ccache = (p0x, p0y, p0z, hold - _CLEAR_SAFETY_M, env.version, cands,
                            cutting, [[p, 0.0, 0.0, 0.0, -1.0] for p in cands])
        if cands or cutting or self._ext_on:
            self._free = _NO_FREE
        else:
            lt = math.sqrt(sum(t * t for t in self._toff)) * (1.0 + 1e-9)
            la1 = self._l2 * (1.0 + 1e-9) + lt
            self._free = (*self._s[0:5], clear - _CLEAR_SAFETY_M, self._l1 * (1.0 + 1e-9) + la1,
                          la1, lt, env.version)
        return cands, cutting

    def _stop_torque(self, i: int, qi: float, vi: float) -> float:
        """Hard stop (spring-damper) beyond a joint limit."""
        lo = self._lo[i]
        if qi < lo:
            return self._kstop[i] * (lo - qi) - self._cstop[i] * vi
        return self._kstop[i] * (self._hi[i] - qi) - self._cstop[i] * vi

    def _step(self, h: float) -> None:
        """One semi-implicit Euler step of length h (straight-line code: this is the hot path)."""
        q0, q1, q2, q3, q4, v0, v1, v2, v3, v4, x0, x1, x2, x3, x4, m0, m1, m2, m3, m4 = self._s
        (l1, l2, tx, ty, tz, ia, ib, m22, w_z, m_z, j_roll, w_pitch, j_pitch,
         k0, c0, b0, d0, k1, c1_, b1, d1, k2, c2_, b2, d2, k3, c3, b3, d3, k4, c4, b4, d4,
         lo0, hi0, lo1, hi1, lo2, hi2, lo3, hi3, lo4, hi4) = self._sc
        sp = _sin(q4)
        # --- free space?  While the rigid tool point stays inside the cached clearance cube
        # nothing can touch it.  Its displacement since the scan is bounded by joint motion
        # times lever arms (la0: base axis to tool, la1: elbow to tool, lt: wrist to tool),
        # so the trigonometry is not even needed to know that.
        f0, f1, f2, f3, f4, cl, la0, la1, lt, ver = self._free
        # |q_i - f_i| as conditional expressions: cheaper than 5 abs() calls, and only the
        # comparison's outcome is used (a -0.0 or the sign of a NaN cannot change it).
        dq0 = q0 - f0
        dq1 = q1 - f1
        dq2 = q2 - f2
        dq3 = q3 - f3
        dq4 = q4 - f4
        if (la0 * (dq0 if dq0 >= 0.0 else -dq0) + la1 * (dq1 if dq1 >= 0.0 else -dq1)
                + (dq2 if dq2 >= 0.0 else -dq2)
                + lt * ((dq3 if dq3 >= 0.0 else -dq3) + (dq4 if dq4 >= 0.0 else -dq4)) < cl
                and ver == self.env.version):
            active = False
        else:
            # --- kinematics of the current state (the same formulas as _geom)
            s1 = _sin(q0)
            c1 = _cos(q0)
            a12 = q0 + q1
            s12 = _sin(a12)
            c12 = _cos(a12)
            phi = a12 + q3
            sf = _sin(phi)
            cf = _cos(phi)
            cp = _cos(q4)
            rtx = cf * cp * tx + sf * ty - cf * sp * tz
            rty = sf * cp * tx - cf * ty - sf * sp * tz
            rtz = -sp * tx - cp * tz
            p0x = l1 * c1 + l2 * c12 + rtx
            p0y = l1 * s1 + l2 * s12 + rty
            p0z = q2 + rtz
            cc = self._ccache
            ax = p0x - cc[0]
            ay = p0y - cc[1]
            az = p0z - cc[2]
            hl = cc[3]
            if (-hl < ax < hl and -hl < ay < hl and -hl < az < hl
                    and cc[4] == self.env.version):
                cands = cc[5]             # the same list the query would return
                cutting = cc[6]
                self._free = _NO_FREE
            else:
                cands, cutting = self._scan(p0x, p0y, p0z)
            rig = self._rig
            active = cands or self._hand_on or cutting or rig[0] or rig[1] or rig[2]
        if active:
            self._dirty = True
            # Tool-point Jacobian columns (see kinematics.tip_jacobian).
            j0x = -l1 * s1 - l2 * s12 - rty
            j0y = l1 * c1 + l2 * c12 + rtx
            j1x = -l2 * s12 - rty
            j1y = l2 * c12 + rtx
            ux = -sp * tx - cp * tz
            uz = -cp * tx + sp * tz
            j4x, j4y = cf * ux, sf * ux
            vtx = j0x * v0 + j1x * v1 - rty * v3 + j4x * v4
            vty = j0y * v0 + j1y * v1 + rtx * v3 + j4y * v4
            vtz = v2 + uz * v4
            fx, fy, fz = self._external_forces(h, cands, cutting, phi, q4, p0x, p0y, p0z,
                                               vtx, vty, vtz)
            e0 = j0x * fx + j0y * fy
            e1 = j1x * fx + j1y * fy
            e2 = fz
            e3 = -rty * fx + rtx * fy
            e4 = j4x * fx + j4y * fy + uz * fz
        else:
            if self._dirty:
                if self._contacts or self._delta[0] or self._delta[1] or self._delta[2]:
                    self._contacts = []
                    self._anchors = {}
                    self._lin = None
                    self._delta = (0.0, 0.0, 0.0)
                    self._fenv = self._ftot = self._fhand = (0.0, 0.0, 0.0)
                    self._cut_node = None
                self._dirty = False
            e0 = e1 = e2 = e3 = e4 = 0.0
        # --- joint springs and motor side (implicit viscous + Coulomb stick), unrolled
        u0, u1, u2, u3, u4 = self._amp
        f0, f1, f2, f3, f4 = self._fcap
        ts0 = k0 * (x0 - q0) + c0 * (m0 - v0)
        a = h / b0
        vp = m0 + a * (u0 - ts0)
        cap = a * f0
        if vp > cap:
            m0 = (vp - cap) / (1.0 + a * d0)
        elif vp < -cap:
            m0 = (vp + cap) / (1.0 + a * d0)
        else:
            m0 = 0.0
        x0 += h * m0
        ts1 = k1 * (x1 - q1) + c1_ * (m1 - v1)
        a = h / b1
        vp = m1 + a * (u1 - ts1)
        cap = a * f1
        if vp > cap:
            m1 = (vp - cap) / (1.0 + a * d1)
        elif vp < -cap:
            m1 = (vp + cap) / (1.0 + a * d1)
        else:
            m1 = 0.0
        x1 += h * m1
        ts2 = k2 * (x2 - q2) + c2_ * (m2 - v2)
        a = h / b2
        vp = m2 + a * (u2 - ts2)
        cap = a * f2
        if vp > cap:
            m2 = (vp - cap) / (1.0 + a * d2)
        elif vp < -cap:
            m2 = (vp + cap) / (1.0 + a * d2)
        else:
            m2 = 0.0
        x2 += h * m2
        ts3 = k3 * (x3 - q3) + c3 * (m3 - v3)
        a = h / b3
        vp = m3 + a * (u3 - ts3)
        cap = a * f3
        if vp > cap:
            m3 = (vp - cap) / (1.0 + a * d3)
        elif vp < -cap:
            m3 = (vp + cap) / (1.0 + a * d3)
        else:
            m3 = 0.0
        x3 += h * m3
        ts4 = k4 * (x4 - q4) + c4 * (m4 - v4)
        a = h / b4
        vp = m4 + a * (u4 - ts4)
        cap = a * f4
        if vp > cap:
            m4 = (vp - cap) / (1.0 + a * d4)
        elif vp < -cap:
            m4 = (vp + cap) / (1.0 + a * d4)
        else:
            m4 = 0.0
        x4 += h * m4
        # --- hard stops on the output side
        if not lo0 <= q0 <= hi0:
            ts0 += self._stop_torque(0, q0, v0)
        if not lo1 <= q1 <= hi1:
            ts1 += self._stop_torque(1, q1, v1)
        if not lo2 <= q2 <= hi2:
            ts2 += self._stop_torque(2, q2, v2)
        if not lo3 <= q3 <= hi3:
            ts3 += self._stop_torque(3, q3, v3)
        if not lo4 <= q4 <= hi4:
            ts4 += self._stop_torque(4, q4, v4)
        # --- output side: coupled theta1/theta2, then the decoupled axes
        c2 = _cos(q1)
        s2 = _sin(q1)
        m11 = ia + 2.0 * ib * c2
        m12 = m22 + ib * c2
        hh = ib * s2
        r1 = ts0 + e0 + hh * (2.0 * v0 * v1 + v1 * v1)
        r2 = ts1 + e1 - hh * v0 * v0
        det = m11 * m22 - m12 * m12
        v0n = v0 + h * (m22 * r1 - m12 * r2) / det
        v1 = v1 + h * (m11 * r2 - m12 * r1) / det
        v0 = v0n
        v2 += h * (ts2 - w_z + e2) / m_z
        v3 += h * (ts3 + e3) / j_roll
        v4 += h * (ts4 - w_pitch * sp + e4) / j_pitch
        self._s = [q0 + h * v0, q1 + h * v1, q2 + h * v2, q3 + h * v3, q4 + h * v4,
                   v0, v1, v2, v3, v4, x0, x1, x2, x3, x4, m0, m1, m2, m3, m4]
        self._stale = True
        # --- spindle (first-order velocity loop)
        if self._rpm != self._spin_target:
            target = self._spin_target
            a = 1.0 - math.exp(-h / self.cfg.spindle.time_constant_s)
            self._rpm += (target - self._rpm) * a
            if abs(self._rpm - target) < 1e-3:
                self._rpm = target

    def _external_forces(self, h: float, cands: list[Primitive], cutting: bool, phi: float,
                         pitch: float, p0x: float, p0y: float, p0z: float, vtx: float,
                         vty: float, vtz: float) -> tuple[float, float, float]:
        """All forces on the tool point (base frame): contacts, cutting, hand, rig.

        Also updates the tool deflection, friction anchors and contact records.
        """
        key = self._rcache_key
        dphi = phi - key[0]
        dpit = pitch - key[1]
        if ((dphi if dphi >= 0.0 else -dphi) + (dpit if dpit >= 0.0 else -dpit) < 1e-3):
            c00, c01, c02, c11, c12, c22 = self._cbase     # _compliance_base, cached
        else:
            c00, c01, c02, c11, c12, c22 = self._compliance_base(phi, pitch)
        # Constant-in-the-solve loads: rig, hand (evaluated at the previous tip) and cutting.
        fcx, fcy, fcz = self._rig
        if self._hand_on:
            d = self._delta                # the tip at the end of the previous step
            tx, ty, tz = p0x + d[0], p0y + d[1], p0z + d[2]
            gx, gy, gz = self._hand_target
            hx = self._hand_k * (gx - tx) - self._hand_c * vtx
            hy = self._hand_k * (gy - ty) - self._hand_c * vty
            hz = self._hand_k * (gz - tz) - self._hand_c * vtz
            mag = math.sqrt(hx * hx + hy * hy + hz * hz)
            if mag > self._hand_max:
                s = self._hand_max / mag
                hx, hy, hz = hx * s, hy * s, hz * s
            self._fhand = (hx, hy, hz)
            fcx, fcy, fcz = fcx + hx, fcy + hy, fcz + hz
        elif self._fhand[0] or self._fhand[1] or self._fhand[2]:
            self._fhand = (0.0, 0.0, 0.0)
        kx = ky = kz = 0.0
        if cutting:
            kx, ky, kz = self._cutting(h, p0x, p0y, p0z, vtx, vty, vtz,
                                       (c00, c01, c02, c11, c12, c22))
        # --- penalty contacts, quasi-static tool: solve  d = C (F(p0 + d) + Fc)
        fsx, fsy, fsz = fcx + kx, fcy + ky, fcz + kz
        r = self._radius
        dx, dy, dz = self._delta
        # Structural damping of sensor + tool, stiffness-proportional (D = beta K): with
        # implicit Euler the balance K d + D (d - d_old)/h = F becomes
        # (1 + g) d = C F + g d_old,  g = beta / h.
        gam = self._beta / h
        ox, oy, oz = gam * dx, gam * dy, gam * dz
        g1 = 1.0 + gam
        tol2 = self._newton_tol2
        lin = self._lin
        if lin is not None and lin[0] is cands and not cutting:
            # the quasi-static solve on the contact law linearised by `_hold_model` (the same
            # Newton iteration and tolerance), while the tool point stays within its radius
            (_, pex, pey, pez, fex, fey, fez, k00, k01, k02, k11, k12, k22, recs0) = lin
            hx, hy, hz = dx, dy, dz
            for _ in range(2):
                ax, ay, az = p0x + hx - pex, p0y + hy - pey, p0z + hz - pez
                if ax * ax + ay * ay + az * az >= _HOLD_RADIUS2:
                    break
                fx = fex - (k00 * ax + k01 * ay + k02 * az)
                fy = fey - (k01 * ax + k11 * ay + k12 * az)
                fz = fez - (k02 * ax + k12 * ay + k22 * az)
                tx_, ty_, tz_ = fx + fsx, fy + fsy, fz + fsz
                gx = g1 * hx - (c00 * tx_ + c01 * ty_ + c02 * tz_) - ox
                gy = g1 * hy - (c01 * tx_ + c11 * ty_ + c12 * tz_) - oy
                gz = g1 * hz - (c02 * tx_ + c12 * ty_ + c22 * tz_) - oz
                if gx * gx + gy * gy + gz * gz < tol2:
                    self._delta = (hx, hy, hz)
                    px, py, pz = p0x + hx, p0y + hy, p0z + hz
                    recs = []
                    for key, pen, nx, ny, nz, kn, damp in recs0:
                        pen -= nx * ax + ny * ay + nz * az
                        fn = kn * pen
                        fd = -fn * damp * (vtx * nx + vty * ny + vtz * nz)
                        if fd < -fn:
                            fd = -fn
                        fx += fd * nx
                        fy += fd * ny
                        fz += fd * nz
                        recs.append((key, pen, nx, ny, nz, px, py, pz, fn + fd))
                    self._contacts = recs
                    self._fenv = (fx, fy, fz)
                    self._ftot = ftot = (fx + fcx, fy + fcy, fz + fcz)
                    return ftot
                # exact for the linear law: the next pass only re-checks the radius
                sx, sy, sz = _solve3(
                    g1 + c00 * k00 + c01 * k01 + c02 * k02, c00 * k01 + c01 * k11 + c02 * k12,
                    c00 * k02 + c01 * k12 + c02 * k22,
                    c01 * k00 + c11 * k01 + c12 * k02, g1 + c01 * k01 + c11 * k11 + c12 * k12,
                    c01 * k02 + c11 * k12 + c12 * k22,
                    c02 * k00 + c12 * k01 + c22 * k02, c02 * k01 + c12 * k11 + c22 * k12,
                    g1 + c02 * k02 + c12 * k12 + c22 * k22,
                    -gx, -gy, -gz)
                hx, hy, hz = hx + sx, hy + sy, hz + sz
        anchors = self._anchors
        # one slot per candidate: [primitive, point, squared clearance there]; a candidate
        # whose query came back empty is not asked again while the tool point stays inside
        # that ball (its query would return nothing: bit-identical to asking)
        slots = self._ccache[7] if cands else ()
        contacts: list = []
        slide: list = []
        fx = fy = fz = 0.0
        niter = self._newton_iterations
        it = 0
        conv = False
        while True:
            it += 1
            px, py, pz = p0x + dx, p0y + dy, p0z + dz
            contacts = []
            for slot in slots:
                c2 = slot[4]
                if c2 > 0.0:
                    ax, ay, az = px - slot[1], py - slot[2], pz - slot[3]
                    if ax * ax + ay * ay + az * az < c2:
                        continue
                prim = slot[0]
                found = prim.query(px, py, pz, r)
                if found:
                    slot[4] = -1.0
                    mat = prim.material
                    name = prim.name
                    for cinfo in found:
                        contacts.append((cinfo, mat, name))
                else:
                    c = prim.clearance(px, py, pz, r) * (1.0 - 1e-9) - 1e-12
                    slot[1], slot[2], slot[3], slot[4] = px, py, pz, c * c if c > 0.0 else 0.0
            fx = fy = fz = 0.0
            k00 = k01 = k02 = k11 = k12 = k22 = 0.0
            slide = []
            for (pen, nx, ny, nz, _key, kaz), mat, mat_key in contacts:
                kn = mat.stiffness_n_per_m
                fn = kn * pen
                fx += fn * nx
                fy += fn * ny
                fz += fn * nz
                kx_ = kn * nx
                k00 += kx_ * nx
                k01 += kx_ * ny
                k02 += kx_ * nz
                ky_ = kn * ny
                k11 += ky_ * ny
                k12 += ky_ * nz
                k22 += kn * nz * nz
                if kaz:
                    # Geometric stiffness of a normal that turns with the azimuth
                    # (d F / d p = fn * kaz * a a^T, a = z x n normalised).
                    hn = nx * nx + ny * ny
                    if hn > 1e-18:
                        kg = -fn * kaz / hn
                        k00 += kg * ny * ny
                        k01 -= kg * nx * ny
                        k11 += kg * nx * nx
                a = None
                best = 0.7       # normals within ~45 degrees are the same contact
                for anx, any_, anz, apt in anchors.get(mat_key, ()):
                    dot = anx * nx + any_ * ny + anz * nz
                    if dot > best:
                        best, a = dot, apt
                if a is None:
                    ex = ey = ez = 0.0
                else:
                    ex, ey, ez = px - a[0], py - a[1], pz - a[2]
                    en = ex * nx + ey * ny + ez * nz
                    ex, ey, ez = ex - en * nx, ey - en * ny, ez - en * nz
                kt = mat.tangential_n_per_m
                et = math.sqrt(ex * ex + ey * ey + ez * ez)
                cap = mat.friction * fn
                s = 1.0
                if kt * et > cap:
                    s = cap / (kt * et)    # sliding: the anchor is dragged along
                kts = kt * s
                fx -= kts * ex
                fy -= kts * ey
                fz -= kts * ez
                # tangent stiffness kts * (I - n n^T)
                k00 += kts * (1.0 - nx * nx)
                k11 += kts * (1.0 - ny * ny)
                k22 += kts * (1.0 - nz * nz)
                k01 -= kts * nx * ny
                k02 -= kts * nx * nz
                k12 -= kts * ny * nz
                slide.append((mat_key, nx, ny, nz, ex * s, ey * s, ez * s))
            tx_, ty_, tz_ = fx + fsx, fy + fsy, fz + fsz
            gx = g1 * dx - (c00 * tx_ + c01 * ty_ + c02 * tz_) - ox
            gy = g1 * dy - (c01 * tx_ + c11 * ty_ + c12 * tz_) - oy
            gz = g1 * dz - (c02 * tx_ + c12 * ty_ + c22 * tz_) - oz
            if gx * gx + gy * gy + gz * gz < tol2:
                conv = True
                break
            # Newton: ((1 + g) I + C K) step = -residual   (not symmetric)
            sx, sy, sz = _solve3(
                g1 + c00 * k00 + c01 * k01 + c02 * k02, c00 * k01 + c01 * k11 + c02 * k12,
                c00 * k02 + c01 * k12 + c02 * k22,
                c01 * k00 + c11 * k01 + c12 * k02, g1 + c01 * k01 + c11 * k11 + c12 * k12,
                c01 * k02 + c11 * k12 + c12 * k22,
                c02 * k00 + c12 * k01 + c22 * k02, c02 * k01 + c12 * k11 + c22 * k12,
                g1 + c02 * k02 + c12 * k12 + c22 * k22,
                -gx, -gy, -gz)
            dx, dy, dz = dx + sx, dy + sy, dz + sz
            if it >= niter:
                break
        # friction anchors of the last evaluation (at px, py, pz)
        new_anchors: dict[str, list] = {}
        for mat_key, nx, ny, nz, ex, ey, ez in slide:
            new_anchors.setdefault(mat_key, []).append(
                (nx, ny, nz, (px - ex, py - ey, pz - ez)))
        self._delta = (dx, dy, dz)
        self._anchors = new_anchors
        self._lin = None
        # (not while moving: the next step would leave the radius anyway)
        if (conv and contacts and not cutting
                and (vtx * vtx + vty * vty + vtz * vtz) * h * h < _HOLD_RADIUS_M ** 2):
            self._lin = self._hold_model(cands, slots, contacts, slide, px, py, pz, fx, fy, fz,
                                         (k00, k01, k02, k11, k12, k22))
        # Hunt-Crossley damping on the approach speed of the (rigid) tool point: passive, and
        # zero at zero penetration so there is no force jump at impact.
        recs = []
        for (pen, nx, ny, nz, key, _), mat, _name in contacts:
            fn = mat.stiffness_n_per_m * pen
            vin = -(vtx * nx + vty * ny + vtz * nz)
            fd = fn * mat.damping_s_per_m * vin
            if fd < -fn:
                fd = -fn
            fx += fd * nx
            fy += fd * ny
            fz += fd * nz
            # raw tuple; truth() turns it into a ContactInfo (dataclasses are slow to build)
            recs.append((key, pen, nx, ny, nz, p0x + dx, p0y + dy, p0z + dz, fn + fd))
        self._contacts = recs
        ex_, ey_, ez_ = fx + kx, fy + ky, fz + kz
        self._fenv = (ex_, ey_, ez_)
        self._ftot = (ex_ + fcx, ey_ + fcy, ez_ + fcz)
        return self._ftot

    def _hold_model(self, cands: list, slots, contacts: list, slide: list, px: float,
                    py: float, pz: float, fx: float, fy: float, fz: float,
                    k: tuple[float, ...]) -> tuple | None:
        """The contact law linearised at a converged tool point, or None if it may not be.

        Within `_HOLD_RADIUS_M` of that point the contact set cannot change (every active
        contact is deeper than twice the radius, every other candidate is farther than its
        clearance bound) and every contact sticks with margin, so the contact force is the
        smooth function F(p) = F_e - K (p - p_e) up to second-order terms: force x curvature
        / rho x radius^2, about 1e-5 N (1e-10 m of tool deflection, a tenth of the Newton
        tolerance) even at the 1e-7 m clamp of the cone's azimuthal curvature.
        """
        rho = _HOLD_RADIUS_M
        for slot in slots:
            c2 = slot[4]
            if c2 == 0.0:
                return None               # touching its boundary without a contact
            if c2 > 0.0:
                ax, ay, az = px - slot[1], py - slot[2], pz - slot[3]
                if math.sqrt(c2) - math.sqrt(ax * ax + ay * ay + az * az) <= rho:
                    return None
        recs = []
        for ((pen, nx, ny, nz, key, _), mat, _name), sl in zip(contacts, slide, strict=True):
            if pen <= 2.0 * rho:
                return None
            et = math.sqrt(sl[4] * sl[4] + sl[5] * sl[5] + sl[6] * sl[6])
            kt = mat.tangential_n_per_m
            if kt * (et + rho) >= mat.friction * mat.stiffness_n_per_m * (pen - rho):
                return None               # sliding, or near it
            recs.append((key, pen, nx, ny, nz, mat.stiffness_n_per_m, mat.damping_s_per_m))
        return (cands, px, py, pz, fx, fy, fz, *k, recs)

    def _cutting(self, h: float, p0x: float, p0y: float, p0z: float, vtx: float, vty: float,
                 vtz: float, cb: tuple[float, ...]) -> tuple[float, float, float]:
        """Burr in bone: a dashpot (c * hardness) in series with the tool, implicit Euler.

        With deflection e = p0 - node:  (C + (h/c) I) F = -(p0 - node_old),  node = p0 + C F.
        Returns the force of the bone on the tool.
        """
        bone = self.env.bone
        r = self._radius
        node = self._cut_node or (p0x, p0y, p0z)
        ev = self._cut_eval_at
        spinning = self._rpm >= self.cfg.spindle.cutting_min_rpm
        # Re-evaluate the engagement when the burr has moved or the spindle state changed
        # (a stalled burr does not move, so motion alone would never notice the spin-up).
        if (spinning != self._cut_spinning
                or abs(node[0] - ev[0]) + abs(node[1] - ev[1]) + abs(node[2] - ev[2])
                > _CUT_UPDATE_M):
            self._cut_c = self._engagement_damping(bone, node, p0x, p0y, p0z, vtx, vty, vtz)
            self._cut_eval_at = node
            self._cut_spinning = spinning
        c = self._cut_c
        if c <= 0.0:
            self._cut_node = None
            return (0.0, 0.0, 0.0)
        a = h / c
        c00, c01, c02, c11, c12, c22 = cb
        fx, fy, fz = _solve3(c00 + a, c01, c02, c01, c11 + a, c12, c02, c12, c22 + a,
                             node[0] - p0x, node[1] - p0y, node[2] - p0z)
        nx = p0x + c00 * fx + c01 * fy + c02 * fz
        ny = p0y + c01 * fx + c11 * fy + c12 * fz
        nz = p0z + c02 * fx + c12 * fy + c22 * fz
        self._cut_node = (nx, ny, nz)
        if self._rpm >= self.cfg.spindle.cutting_min_rpm:
            ra = self._cut_removed_at
            if abs(nx - ra[0]) + abs(ny - ra[1]) + abs(nz - ra[2]) > 0.5 * bone.voxel:
                self._removed_m3 += bone.remove_sphere(nx, ny, nz, r)
                self._cut_removed_at = (nx, ny, nz)
        return (fx, fy, fz)

    def _engagement_damping(self, bone, node: tuple[float, float, float], p0x: float,
                            p0y: float, p0z: float, vtx: float, vty: float,
                            vtz: float) -> float:
        """Cutting dashpot coefficient from the material ahead of the burr.

        Engagement is the cosine-weighted fraction of the leading hemisphere (direction of the
        push on the burr, else of its motion) of a shell just outside the burr that is bone,
        times the hardness there: that is the projected area that must be cut per unit feed.
        """
        r = self._radius + _CUT_LOOKAHEAD_M
        dx, dy, dz = p0x - node[0], p0y - node[1], p0z - node[2]
        n = math.sqrt(dx * dx + dy * dy + dz * dz)
        if n < 1e-9:
            dx, dy, dz = vtx, vty, vtz
            n = math.sqrt(dx * dx + dy * dy + dz * dz)
        if n < 1e-9:
            return 0.0
        dx, dy, dz = dx / n, dy / n, dz / n
        total = 0.0
        weight = 0.0
        for sx, sy, sz in bone.directions:
            cosang = sx * dx + sy * dy + sz * dz
            if cosang <= 0.0:
                continue
            weight += cosang
            total += cosang * bone.hardness_at(node[0] + r * sx, node[1] + r * sy,
                                               node[2] + r * sz)
        if weight <= 0.0 or total <= 0.0:
            return 0.0
        eng = total / weight
        f = self.cfg.femur
        coef = (f.cutting_damping_n_s_per_m if self._rpm >= self.cfg.spindle.cutting_min_rpm
                else f.stalled_damping_n_s_per_m)
        return coef * eng
