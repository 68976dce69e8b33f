"""The plant: 5-axis SCARA with compliant joints, force sensor, tools and contact workspace.

`Plant` keeps the state of the arm, integrates it (`advance_to`), and reports the truth; the
parts it is made of each have a module: `plant.drives` (amplifiers, brakes, spindle),
`plant.sensors` (force sensor electronics, encoders, end-effector compliance),
`plant.tool_contact` (the quasi-static tool solve: contacts, hand, rig), `plant.cutting` (the
burr in the bone), `plant.workspace` (the primitives of the work cell).

Integration scheme (why it does not need a small step): the tool is solved quasi-statically
(`plant.tool_contact`), so the arm sees at most the series stiffness of the end-effector and
the surface.  The arm (motor shafts and output shafts joined by the joint compliance) is
integrated with the semi-implicit (symplectic) Euler method at steps of at most `max_step_s`.
Viscous and Coulomb friction on the motor side are implicit (exact stick, no
regularisation creep), so friction and brakes never limit the step either.

Every hot path is plain Python floats: on 5-vectors numpy's call overhead exceeds the work.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from plant import joint_step, kinematics
from plant.config import PITCH, PlantConfig, ToolSpec, Z
from plant.contact import Primitive
from plant.drives import Drives
from plant.events import PlantEvents
from plant.free_space import NO_FREE, free_cube
from plant.sensors import Encoders, ForceSensor, tool_compliance_flange
from plant.tool_contact import ToolContact
from plant.truth import ContactInfo, Probe, Truth
from plant.workspace import Workspace, build_default

_tuple_new = tuple.__new__
_NO_LOADS = (0.0, 0.0, 0.0, 0.0, 0.0)  # tool loads in free space


class JointConst(NamedTuple):
    """One joint's drive train and stops, output-referred: the joint spring and its
    structural damping, the reflected motor inertia, the viscous friction, the limits and the
    hard stop's spring and damper (the field order is `joint_step`'s row layout)."""

    stiffness: float
    damping: float
    inertia: float
    viscous: float
    lower: float
    upper: float
    stop_stiffness: float
    stop_damping: float


class Plant(PlantEvents):
    """Continuous-time physics with `advance_to(t_ns)`; inputs are zero-order held."""

    def __init__(self, cfg: PlantConfig, rng: np.random.Generator) -> None:
        self.cfg = cfg
        self.rng = rng
        e = cfg.errors
        self._l1 = cfg.geometry.l1_m + e.l1_m          # true geometry
        self._l2 = cfg.geometry.l2_m + e.l2_m
        js = cfg.joints
        self._drives = Drives(cfg)
        self._encoders = Encoders(js, e.joint_offsets)
        self._sensor = ForceSensor(cfg.sensor, e.sensor_rotation_rad,
                                   cfg.geometry.sensor_offset_m, cfg.gravity_mps2, rng)
        self._k = [j.stiffness for j in js]
        self._trans = [j.transmission for j in js]
        joints = [JointConst(j.stiffness, j.damping, j.reflected_motor_inertia,
                             j.viscous_friction, j.lower_limit, j.upper_limit,
                             j.stop_stiffness or j.stiffness, 5.0 * j.damping) for j in js]
        self._max_step_s = cfg.max_step_s
        lk = cfg.links
        g = cfg.gravity_mps2
        self._m_z = js[Z].output_inertia
        self._w_z = cfg.gravity_load
        self._j_roll = js[3].output_inertia
        self._j_pitch = js[PITCH].output_inertia
        self._w_pitch = lk.pitch_gravity_moment_kgm * g
        # SCARA inertia constants: M11 = a + 2 b c2, M12 = d + b c2, M22 = d; h = b s2
        self._ia = (lk.i1_kgm2 + lk.m1_kg * lk.lc1_m ** 2 + lk.i2_kgm2 + lk.m2_kg * lk.lc2_m ** 2
                    + lk.m2_kg * self._l1 ** 2)
        self._ib = lk.m2_kg * self._l1 * lk.lc2_m
        self._id = lk.i2_kgm2 + lk.m2_kg * lk.lc2_m ** 2
        # The step's constants, laid out as joint_step.step reads them.
        c = joint_step.vector(joint_step.N_CONST)
        consts = [x for j in joints for x in j]
        consts += [self._ia, self._ib, self._id, self._w_z, self._m_z, self._j_roll,
                   self._j_pitch, self._w_pitch]
        c[:] = consts
        self._c = c
        self.workspace: Workspace = build_default(cfg) if cfg.with_environment else Workspace()
        self._contact = ToolContact(cfg, self.workspace)
        self._tool_name = ""
        self.select_tool(cfg.initial_tool)
        self._pins_cache: tuple | None = None
        self._t_ns = 0
        self.reset_state(cfg.initial_q)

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
        # The integrator's own copy (a float64 array for numba's kernel; else the list).
        x = joint_step.vector(20)
        self._x: list[float] | np.ndarray
        if isinstance(x, list):
            self._x = self._s
        else:
            x[:] = self._s
            self._x = x
        self._contact.reset()
        self._invalidate()
        self._geom()

    def select_tool(self, name: str) -> None:
        """Mount a tool (ball_probe, cutter): sets the tool transform and its compliance."""
        tool = self.cfg.tool(name)
        self._tool_name = name
        self._mount(tool)

    def _mount(self, tool: ToolSpec) -> None:
        """Put `tool` (a spec, maybe a broken one) on the flange: its transform, compliance."""
        self._tool = tool
        tx, ty, tz = tool.offset_m
        ex, ey, ez = self.cfg.errors.tool_offset_m
        self._toff = (tx + ex, ty + ey, tz + ez)
        self._contact.set_tool(tool, tool_compliance_flange(
            tool, self.cfg.sensor, self.cfg.geometry.sensor_offset_m, self._toff))
        self._invalidate()
        if hasattr(self, "_s"):
            self._geom()

    @property
    def tool(self) -> str:
        """Name of the mounted tool."""
        return self._tool_name

    # ------------------------------------------------------------------ inputs
    def set_amp_input(self, axis: int, volts: float) -> None:
        """Amplifier command of axis 0..4 (current mode) or 5 (spindle, velocity mode)."""
        self._drives.set_input(axis, volts)

    def set_amp_enable(self, axis: int, on: bool) -> None:
        """Amplifier enable line; a disabled amplifier gives no current (and sets the brake)."""
        self._drives.set_enable(axis, on)

    def set_power(self, on: bool) -> None:
        """Motor power rail (after the relay contacts)."""
        self._drives.set_power(on)

    def power_rail(self) -> bool:
        """Is the amplifier power rail live."""
        return self._drives.power

    def set_hand(self, on: bool, target_m: tuple[float, float, float] | None = None,
                 stiffness_n_per_m: float | None = None,
                 damping_n_s_per_m: float | None = None) -> None:
        """Surgeon's hand: a spring-damper pulling the tool point towards target."""
        self._contact.set_hand(on, target_m, stiffness_n_per_m, damping_n_s_per_m)
        self._invalidate()

    def set_tool_force(self, force_n: tuple[float, float, float]) -> None:
        """Test rig: a constant force (base frame) on the tool point, e.g. a hung weight."""
        self._contact.set_rig(force_n)
        self._invalidate()

    def add_primitive(self, prim: Primitive, probe_only: bool = False) -> None:
        """An obstacle appears (or any primitive is added/replaced by name)."""
        self.workspace.add(prim, probe_only)
        self._invalidate()

    def remove_primitive(self, name: str) -> None:
        """An obstacle is taken away."""
        self.workspace.remove(name)
        self._contact.forget(name)
        self._invalidate()

    def set_bone_hardness_scale(self, scale: float) -> None:
        """Plant event "hard bone": multiply the bone's hardness field."""
        if self.workspace.bone is not None:
            self.workspace.bone.hardness_scale = float(scale)
        self._invalidate()

    def _invalidate(self) -> None:
        """Drop every cached result derived from the inputs (the one place that does): the
        free-space cube here and the tool contact's caches."""
        self._free = NO_FREE
        self._contact.invalidate()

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
        return self._encoders.motor(axis, self._s[10 + axis])

    def output_encoder_counts(self, axis: int) -> int:
        """Redundant encoder (output shaft), quantised to whole quadrature counts."""
        return self._encoders.output(axis, self._s[axis])

    def sensor_wrench(self) -> tuple[float, ...]:
        """Noise-free wrench the tool exerts on the sensor, sensor frame (N, N m)."""
        if self._stale:
            self._geom()
        return self._sensor.wrench(self._g, self._s[PITCH], self._w, self._tip,
                                   self._contact.f_total, self._tool)

    def force_sensor_volts(self) -> tuple[float, ...]:
        """The six analog outputs: gain * load + offset + noise, clipped at saturation
        (a tuple of 6 floats; the noise comes from the plant's generator)."""
        return self._sensor.volts(self.sensor_wrench())

    def spindle_rpm(self) -> float:
        """Spindle speed (for the spindle amplifier's tachometer output)."""
        return self._drives.rpm

    # ------------------------------------------------------------------ truth
    def _pin_points(self) -> tuple[tuple, tuple]:
        """Pin socket mouths and seated-ball centres (cached until the workspace changes)."""
        c = self._pins_cache
        ver = self.workspace.version
        if c is None or c[0] != ver:
            rb = self.cfg.tool("ball_probe").radius_m
            sockets = tuple(p.axis_point() for p in self.workspace.pins)
            seats = tuple(p.seat_point(rb) for p in self.workspace.pins)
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
        tc = self._contact
        dr = self._drives
        r = self._tool.radius_m
        return Truth(
            t_s=self._t_ns * 1e-9, q=q, qd=tuple(st[5:10]),
            motor_q=xm, motor_qd=tuple(st[15:20]),
            motor_angle_rad=tuple(x / t for x, t in zip(xm, self._trans, strict=True)),
            motor_torque=tuple(dr.torque), tip_m=self._tip, tip_rigid_m=self._p0,
            yaw_rad=q[0] + q[1] + q[3], pitch_rad=q[PITCH],
            rotation=self._R, tool=self._tool_name, contact_force_n=tc.f_env,
            hand_force_n=tc.f_hand, rig_force_n=tc.rig, contacts=tuple(
                ContactInfo(k, pen, (nx, ny, nz), (cx - r * nx, cy - r * ny, cz - r * nz),
                            (f * nx, f * ny, f * nz))
                for k, pen, nx, ny, nz, cx, cy, cz, f in tc.contacts),
            pin_sockets_m=sockets, pin_seats_m=seats,
            removed_volume_m3=tc.cutting.removed_m3, spindle_rpm=dr.rpm, power=dr.power,
            brakes=tuple(dr.brake_engaged(i) for i in range(5)))

    def probe(self) -> Probe:
        """Cheap subset of `truth()` for high-rate oracles: a `Probe` named tuple
        (tip_x_m, tip_y_m, tip_z_m, yaw_rad, pitch_rad, contact_force_n, q0..q4, power).

        Same values as truth().tip_m, .yaw_rad, .pitch_rad, |.contact_force_n|, .q, .power.
        """
        q0, q1, q2, q3, q4 = self._s[0:5]
        d0, d1, d2 = self._contact.delta
        if self._stale:
            # only the tool point is needed: the rigid point plus the end-effector deflection
            s1, c1 = math.sin(q0), math.cos(q0)
            a12 = q0 + q1
            s12, c12 = math.sin(a12), math.cos(a12)
            phi = a12 + q3
            sf, cf = math.sin(phi), math.cos(phi)
            sp, cp = math.sin(q4), math.cos(q4)
            tx, ty, tz = self._toff
            tipx = self._l1 * c1 + self._l2 * c12 + (cf * cp * tx + sf * ty - cf * sp * tz) + d0
            tipy = self._l1 * s1 + self._l2 * s12 + (sf * cp * tx - cf * ty - sf * sp * tz) + d1
            tipz = q2 + (-sp * tx - cp * tz) + d2
        else:
            tipx, tipy, tipz = self._tip
        fx, fy, fz = self._contact.f_env
        return _tuple_new(Probe, (tipx, tipy, tipz, q0 + q1 + q3, q4,
                                  math.sqrt(fx * fx + fy * fy + fz * fz),
                                  q0, q1, q2, q3, q4, self._drives.power))

    def bone_swept(self) -> list[tuple[float, float, float, float]]:
        """Swept-sphere record of the cutter (x, y, z, radius), for overcut checks."""
        bone = self.workspace.bone
        return list(bone.swept) if bone is not None else []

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
        d = self._contact.delta
        self._tip = (wx + rtx + d[0], wy + rty + d[1], zq + rtz + d[2])
        self._stale = False

    @property
    def _R(self) -> tuple[tuple[float, float, float], ...]:
        if self._stale:
            self._geom()
        g = self._g
        return kinematics.flange_rotation(g[4], self._s[PITCH])

    def _step(self, h: float) -> None:
        """One semi-implicit Euler step of length h: tool loads, then the joint step (the
        motor sides and output sides: `joint_step.joint_step`, compiled by mypyc in a wheel
        build, or numba's compilation of it)."""
        s = self._s
        q0, q1, q2, q3, q4 = s[0:5]
        # --- free space?  While the rigid tool point stays inside the cached clearance cube
        # nothing can touch it.  Its displacement since the scan is bounded by joint motion
        # times lever arms, so the trigonometry is not even needed to know that.
        f0, f1, f2, f3, f4, clear, lever0, lever1, lever_tool, version = self._free
        if (lever0 * abs(q0 - f0) + lever1 * abs(q1 - f1) + abs(q2 - f2)
                + lever_tool * (abs(q3 - f3) + abs(q4 - f4)) < clear
                and version == self.workspace.version):
            loads = _NO_LOADS
        else:
            loads = self._tool_loads(h, s[0:5], s[5:10], math.sin(q4))
        x = self._x
        if isinstance(x, list):
            # The plain step on the state itself, called directly: in a compiled build it is
            # machine code (mypyc) and this a native call, with no argument boxing.
            joint_step.joint_step(x, self._drives.inputs, loads, self._c, h)
        else:  # numba's kernel, on its float64 copy of the state
            joint_step.step(x, self._drives.inputs, loads, self._c, h)
            self._s = x.tolist()
        self._stale = True
        if self._drives.rpm != self._drives.spin_target_rpm:
            self._drives.step_spindle(h)

    def _tool_loads(self, h: float, q: list[float], v: list[float],
                    sp: float) -> tuple[float, float, float, float, float]:
        """Generalised forces (J^T F) of everything acting at the tool point, or zeros
        when nothing is near the tool and no hand or rig acts."""
        q0, q1, q2, q3, q4 = q
        l1, l2 = self._l1, self._l2
        tx, ty, tz = self._toff
        # --- kinematics of the current state (the same formulas as _geom)
        s1 = math.sin(q0)
        c1 = math.cos(q0)
        a12 = q0 + q1
        s12 = math.sin(a12)
        c12 = math.cos(a12)
        phi = a12 + q3
        sf = math.sin(phi)
        cf = math.cos(phi)
        cp = math.cos(q4)
        rtx = cf * cp * tx + sf * ty - cf * sp * tz
        rty = sf * cp * tx - cf * ty - sf * sp * tz
        rtz = -sp * tx - cp * tz
        p0x = l1 * c1 + l2 * c12 + rtx
        p0y = l1 * s1 + l2 * s12 + rty
        p0z = q2 + rtz
        tc = self._contact
        cands, cutting, clear = tc.candidates(p0x, p0y, p0z)
        if clear is None or cands or cutting or tc.external_on:
            self._free = NO_FREE
        else:
            self._free = free_cube(self._s[0:5], self._l1, self._l2, self._toff, clear,
                                    self.workspace.version)
        rig = tc.rig
        if not (cands or tc.hand_on or cutting or rig[0] or rig[1] or rig[2]):
            tc.release()
            return (0.0, 0.0, 0.0, 0.0, 0.0)
        v0, v1, v2, v3, v4 = v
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
        fx, fy, fz = tc.forces(h, cands, cutting, self._drives.rpm, phi, q4, p0x, p0y, p0z,
                               vtx, vty, vtz)
        return (j0x * fx + j0y * fy, j1x * fx + j1y * fy, fz, -rty * fx + rtx * fy,
                j4x * fx + j4y * fy + uz * fz)
