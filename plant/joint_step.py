"""The arm's integration step (joints and output side), compiled by mypyc or by numba.

`joint_step` is one semi-implicit Euler step of length h of the five joints: the spring
torque, the motor side (viscous friction implicit, Coulomb friction and the brake an exact
stick), the hard stops, then the output side (coupled theta1/theta2, the decoupled axes).  It
updates the state in place and is written once, in plain Python on indexable sequences, so the
same source runs as Python (on lists) and compiled by numba (on float64 arrays): the
arithmetic is the same operations in the same order, no fast-math, so both give the same bits
(tests/test_joint_step.py checks it).

In a wheel build (`pip install .`) mypyc compiles this module with the others
(docs/performance.md, "The compiled build"): `joint_step` is then machine code on lists,
called without numba's dispatch or a copy of the state, and every setting runs it (`KERNEL`
is "mypyc"; "numba" warns, since numba compiles Python source and cannot take it).

Where the sources run (an editable install), `KERNEL` says which one `Plant` uses, chosen by
the environment variable ROBODOC_EMU_KERNEL: "auto" (the default) compiles the step when
numba imports (a run-time dependency) and runs the plain step otherwise; "numba" asks for the
compiled step (a warning and the plain step without numba); "python" forces the plain step;
any other value is an error (`plant.kernel_env.KernelChoiceError`; one line and exit status 2
from the command line).
The choice is made on the first use of `step` or `KERNEL`, not at import.  With numba's
on-disk cache (`cache=True`, in NUMBA_CACHE_DIR, by default `numba_cache_dir()`) a run pays
the import and a cache load, about 1 s of CPU, which the compiled step wins back within the
reference scenario (docs/performance.md has the figures).
"""

from __future__ import annotations

import math
import os
import warnings
from pathlib import Path
from typing import Any, Final

from plant.kernel_env import ENV_VAR, kernel_choice

# Layout of the constants vector `c` (one row of 8 per joint, then the arm's own numbers).
# Final: constants in the compiled step, not a lookup in the module's dict at every use.
JOINT_STRIDE: Final = 8  # stiffness, damping, inertia, viscous, lower, upper, stop k, stop c
ARM: Final = 5 * JOINT_STRIDE  # ia, ib, id, w_z, m_z, j_roll, j_pitch, w_pitch
N_CONST: Final = ARM + 8


def joint_step(s: list[float], u: list[float], e: tuple[float, float, float, float, float],
               c: list[float], h: float) -> None:
    """One step of length h (s) of the state s (q[5], v[5], motor q[5], motor v[5]) under the
    drive inputs u (torque[5], friction capacity[5]) and the tool loads e (generalised forces,
    5), with the constants c (layout above).  In place.  The types are those of the plain and
    the mypyc-compiled step; numba's compilation takes float64 arrays for s, u and c."""
    ts0 = ts1 = ts2 = ts3 = ts4 = 0.0
    for i in range(5):
        o = i * JOINT_STRIDE
        qi = s[i]
        vi = s[5 + i]
        xm = s[10 + i]
        vm = s[15 + i]
        t = c[o] * (xm - qi) + c[o + 1] * (vm - vi)
        a = h / c[o + 2]
        vp = vm + a * (u[i] - t)
        cap = a * u[5 + i]
        if vp > cap:
            vm = (vp - cap) / (1.0 + a * c[o + 3])
        elif vp < -cap:
            vm = (vp + cap) / (1.0 + a * c[o + 3])
        else:
            vm = 0.0
        s[10 + i] = xm + h * vm
        s[15 + i] = vm
        lo = c[o + 4]
        hi = c[o + 5]
        if qi < lo:  # hard stop (spring-damper) beyond a joint limit
            t += c[o + 6] * (lo - qi) - c[o + 7] * vi
        elif not qi <= hi:  # (a NaN position takes this branch, as it always did)
            t += c[o + 6] * (hi - qi) - c[o + 7] * vi
        if i == 0:
            ts0 = t
        elif i == 1:
            ts1 = t
        elif i == 2:
            ts2 = t
        elif i == 3:
            ts3 = t
        else:
            ts4 = t
    q0, q1, q2, q3, q4 = s[0], s[1], s[2], s[3], s[4]
    v0, v1, v2, v3, v4 = s[5], s[6], s[7], s[8], s[9]
    ia, ib, m22 = c[ARM], c[ARM + 1], c[ARM + 2]
    c2 = math.cos(q1)
    s2 = math.sin(q1)
    m11 = ia + 2.0 * ib * c2
    m12 = m22 + ib * c2
    hh = ib * s2
    r1 = ts0 + e[0] + hh * (2.0 * v0 * v1 + v1 * v1)
    r2 = ts1 + e[1] - hh * v0 * v0
    det = m11 * m22 - m12 * m12
    v0n = v0 + h * (m22 * r1 - m12 * r2) / det
    v1 = v1 + h * (m11 * r2 - m12 * r1) / det
    v0 = v0n
    v2 += h * (ts2 - c[ARM + 3] + e[2]) / c[ARM + 4]
    v3 += h * (ts3 + e[3]) / c[ARM + 5]
    v4 += h * (ts4 - c[ARM + 7] * math.sin(q4) + e[4]) / c[ARM + 6]
    s[0] = q0 + h * v0
    s[1] = q1 + h * v1
    s[2] = q2 + h * v2
    s[3] = q3 + h * v3
    s[4] = q4 + h * v4
    s[5] = v0
    s[6] = v1
    s[7] = v2
    s[8] = v3
    s[9] = v4


def numba_cache_dir() -> Path:
    """Where the compiled step is cached by default: the user's cache directory
    ($XDG_CACHE_HOME, else ~/.cache), under robodoc-emulator/numba."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "robodoc-emulator" / "numba"


# True in a wheel build that compiled this module with mypyc (docs/performance.md): then
# `joint_step` is machine code already, and numba, which compiles Python source, cannot take it.
MYPYC = __file__.endswith((".so", ".pyd"))


def _compile(choice: str) -> tuple[Any, str]:
    """The step for a ROBODOC_EMU_KERNEL value, and its name ("python", "mypyc" or "numba")."""
    choice = kernel_choice({ENV_VAR: choice})  # KernelChoiceError for a value naming none
    if MYPYC:
        if choice == "numba":
            warnings.warn("ROBODOC_EMU_KERNEL=numba but this build compiled the joint step "
                          "with mypyc, which numba cannot recompile: the mypyc step runs",
                          stacklevel=2)
        return joint_step, "mypyc"
    if choice == "python":
        return joint_step, "python"
    # numba's cache beside this file would outlive `pip uninstall` (files it did not install):
    # the package directory left behind, holding only the cache, then shadows a later
    # editable install of the same name.  A user cache directory instead, unless one is set.
    if "NUMBA_CACHE_DIR" not in os.environ:
        cache = numba_cache_dir()
        try:
            cache.mkdir(parents=True, exist_ok=True)
        except OSError:  # no writable home: numba's own choice of place
            pass
        else:
            os.environ["NUMBA_CACHE_DIR"] = str(cache)
    try:
        import numba
    except ImportError:
        if choice == "numba":
            warnings.warn("ROBODOC_EMU_KERNEL=numba but numba is not installed: the plain "
                          "joint step runs (pip install numba)", stacklevel=2)
        return joint_step, "python"
    # No fast-math: the compiled step must give the plain step's bits.  cache=True keeps the
    # machine code across runs, in NUMBA_CACHE_DIR.
    return numba.njit(cache=True, nogil=True)(joint_step), "numba"


# `step` and `KERNEL` are chosen on first use (module __getattr__ below), not at import: the
# command line checks the setting first and refuses a bad one in one line
# (harness/cli.py), which it could not do if importing the plant already raised.
step: Any
KERNEL: str


def __getattr__(name: str) -> Any:
    """`step` and `KERNEL`, compiled by ROBODOC_EMU_KERNEL on first access (then plain
    module attributes)."""
    if name in ("step", "KERNEL"):
        global step, KERNEL
        step, KERNEL = _compile(kernel_choice())
        return globals()[name]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def vector(n: int) -> Any:
    """A zeroed vector of n floats of the kind `step` takes: a float64 array for numba's
    kernel, a list for the plain and the mypyc one (plain Python on numpy scalars would be
    slower still)."""
    if (globals().get("KERNEL") or __getattr__("KERNEL")) == "numba":
        import numpy as np

        return np.zeros(n)
    return [0.0] * n
