"""Drives: the five joint amplifiers with their fail-safe brakes, and the spindle.

May touch: the drive inputs (amplifier command volts, enable lines, the power rail) and what
they produce (output-referred motor torque per joint, brake/friction capacity per joint, the
spindle speed).  Nothing here holds the arm's state: `Plant` reads `torque` and `friction_cap`
in its step and calls `step_spindle`.
"""

from __future__ import annotations

import math

from plant import joint_step
from plant.config import SPINDLE, PlantConfig

DAC_LIMIT_V = 10.0   # amplifier command range, +-


def clip(x: float, lo: float, hi: float) -> float:
    """x limited to [lo, hi]."""
    return lo if x < lo else (hi if x > hi else x)


class Drives:
    """Current-mode joint amplifiers (axes 0..4) and the velocity-mode spindle (axis 5)."""

    def __init__(self, cfg: PlantConfig) -> None:
        js = cfg.joints[:5]
        self._spindle = cfg.spindle
        self._coulomb = [j.coulomb_friction for j in js]
        self._brake = [j.brake_holding for j in js]
        # per joint: (current limit A, transconductance A/V, Kt N m/A, transmission)
        self._amp_const = [(j.current_limit_a, j.amps_per_volt, j.torque_constant_nm_per_a,
                            j.transmission) for j in js]
        self._volts = [0.0] * 6
        self._requested = [0.0] * 6       # last requested volts (before clipping)
        self._enable = [False] * 6
        self._power = False
        self.torque = [0.0] * 5           # amplifier output, output-referred (N m, N)
        self.friction_cap = [0.0] * 5     # Coulomb friction plus the brake when it holds
        self.inputs = joint_step.vector(10)  # torque then friction_cap, as joint_step reads them
        self.spin_target_rpm = 0.0
        self.rpm = 0.0
        self._update_all()

    @property
    def power(self) -> bool:
        """Is the amplifier power rail live."""
        return self._power

    def brake_engaged(self, axis: int) -> bool:
        """Does the fail-safe brake of joint `axis` hold."""
        return self.friction_cap[axis] > self._coulomb[axis]

    def set_input(self, axis: int, volts: float) -> None:
        """Amplifier command of axis 0..4 (current mode) or 5 (spindle, velocity mode)."""
        v = float(volts)
        if v == self._requested[axis]:
            return                        # zero-order hold: nothing changed
        self._requested[axis] = v
        self._volts[axis] = clip(v, -DAC_LIMIT_V, DAC_LIMIT_V)
        self._update(axis)

    def set_enable(self, axis: int, on: bool) -> None:
        """Amplifier enable line; a disabled amplifier gives no current (and sets the brake)."""
        self._enable[axis] = bool(on)
        self._update(axis)

    def set_power(self, on: bool) -> None:
        """Motor power rail (after the relay contacts)."""
        self._power = bool(on)
        self._update_all()

    def _update_all(self) -> None:
        for axis in range(6):
            self._update(axis)

    def _update(self, axis: int) -> None:
        live = self._power and self._enable[axis]
        if axis == SPINDLE:
            sp = self._spindle
            self.spin_target_rpm = (clip(self._volts[SPINDLE] * sp.rpm_per_volt, -sp.max_rpm,
                                         sp.max_rpm) if live else 0.0)
            return
        if live:
            ilim, apv, kt, trans = self._amp_const[axis]
            torque = clip(apv * self._volts[axis], -ilim, ilim) * kt / trans
        else:
            torque = 0.0
        # Fail-safe brake: released only while the axis is powered and enabled.
        cap = self._coulomb[axis] + (0.0 if live else self._brake[axis])
        self.torque[axis] = self.inputs[axis] = torque
        self.friction_cap[axis] = self.inputs[5 + axis] = cap

    def step_spindle(self, h: float) -> None:
        """First-order velocity loop of the spindle over h seconds (at its target: no change)."""
        target = self.spin_target_rpm
        a = 1.0 - math.exp(-h / self._spindle.time_constant_s)
        self.rpm += (target - self.rpm) * a
        if abs(self.rpm - target) < 1e-3:
            self.rpm = target
