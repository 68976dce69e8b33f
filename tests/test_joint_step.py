"""The compiled joint step against the plain one, and the plain one against the equations.

`plant.joint_step.step` is numba's compilation of `joint_step.joint_step` when numba is
installed: the two must give the same bits on states the scenarios never reach (random
positions beyond the hard stops, sticking and slipping motors, tool loads).
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from plant import PlantConfig, joint_step
from plant.config import PITCH, Z
from plant.kernel_env import KernelChoiceError

ROOT = Path(__file__).resolve().parents[1]
# numba compiles the step's Python source; a mypyc build has machine code in its place (its
# step's bits are checked against the sources' by tests/test_compiled_build.py)
_NUMBA_SOURCE = pytest.mark.skipif(joint_step.MYPYC, reason="a mypyc build: no source for numba")


def _consts(cfg: PlantConfig) -> list[float]:
    """The constants row the Plant builds, rebuilt here from the configuration."""
    from plant import Plant

    p = Plant(cfg, np.random.default_rng(0))
    return [float(x) for x in p._c]  # noqa: SLF001 - the layout under test


def _random_case(rng: np.random.Generator, cfg: PlantConfig):
    js = cfg.joints[:5]
    q = [rng.uniform(j.lower_limit - 0.05, j.upper_limit + 0.05) for j in js]
    v = rng.normal(0.0, 0.5, 5).tolist()
    xm = [qi + rng.normal(0.0, 1e-3) for qi in q]
    vm = rng.normal(0.0, 0.5, 5).tolist()
    u = rng.normal(0.0, 50.0, 5).tolist() + rng.uniform(0.0, 80.0, 5).tolist()
    e = tuple(rng.normal(0.0, 20.0, 5).tolist()) if rng.random() < 0.5 else (0.0,) * 5
    h = float(rng.uniform(1e-6, cfg.max_step_s))
    return q + v + xm + vm, u, e, h


def test_plain_step_follows_the_equations() -> None:
    """One step, computed here from the textbook form: joint spring torque, implicit viscous
    motor update with the Coulomb stick, then M(q) qdd = tau + e - C(q, qd) for theta1/2."""
    cfg = PlantConfig()
    c = _consts(cfg)
    rng = np.random.default_rng(1)
    for _ in range(50):
        s, u, e, h = _random_case(rng, cfg)
        got = list(s)
        joint_step.joint_step(got, u, e, c, h)
        tau = []
        for i, j in enumerate(cfg.joints[:5]):
            k, d = j.stiffness, j.damping
            t = k * (s[10 + i] - s[i]) + d * (s[15 + i] - s[5 + i])
            a = h / j.reflected_motor_inertia
            vp = s[15 + i] + a * (u[i] - t)
            slip = max(0.0, abs(vp) - a * u[5 + i])
            vm = math.copysign(slip, vp) / (1.0 + a * j.viscous_friction) if slip else 0.0
            assert got[15 + i] == pytest.approx(vm, rel=1e-12, abs=1e-15)
            assert got[10 + i] == pytest.approx(s[10 + i] + h * vm, rel=1e-12, abs=1e-15)
            lo, hi = j.lower_limit, j.upper_limit
            ks, cs = (j.stop_stiffness or k), 5.0 * d
            if s[i] < lo:
                t += ks * (lo - s[i]) - cs * s[5 + i]
            elif s[i] > hi:
                t += ks * (hi - s[i]) - cs * s[5 + i]
            tau.append(t)
        ia, ib, idd = c[joint_step.ARM:joint_step.ARM + 3]
        m = np.array([[ia + 2 * ib * math.cos(s[1]), idd + ib * math.cos(s[1])],
                      [idd + ib * math.cos(s[1]), idd]])
        hh = ib * math.sin(s[1])
        rhs = np.array([tau[0] + e[0] + hh * (2 * s[5] * s[6] + s[6] ** 2),
                        tau[1] + e[1] - hh * s[5] ** 2])
        acc = np.linalg.solve(m, rhs)
        assert got[5] == pytest.approx(s[5] + h * acc[0], rel=1e-9, abs=1e-12)
        assert got[6] == pytest.approx(s[6] + h * acc[1], rel=1e-9, abs=1e-12)
        links = cfg.links
        w_z = cfg.gravity_load
        assert got[7] == pytest.approx(
            s[7] + h * (tau[2] - w_z + e[2]) / cfg.joints[Z].output_inertia, rel=1e-12)
        w_p = links.pitch_gravity_moment_kgm * cfg.gravity_mps2
        assert got[9] == pytest.approx(
            s[9] + h * (tau[4] - w_p * math.sin(s[4]) + e[4]) / cfg.joints[PITCH].output_inertia,
            rel=1e-12)
        for i in range(5):  # symplectic: positions move with the new velocities
            assert got[i] == pytest.approx(s[i] + h * got[5 + i], rel=1e-12, abs=1e-15)


@_NUMBA_SOURCE
def test_compiled_step_gives_the_plain_steps_bits() -> None:
    """numba's compilation of the same source, on float64 arrays, against the plain Python on
    lists: identical bits, step after step, including hard stops and sticking motors."""
    numba = pytest.importorskip("numba")
    compiled = numba.njit(joint_step.joint_step)  # not the module's choice: always compiled
    cfg = PlantConfig()
    c = _consts(cfg)
    ca = np.array(c)
    rng = np.random.default_rng(2)
    for _ in range(200):
        s, u, e, h = _random_case(rng, cfg)
        plain, arr = list(s), np.array(s)
        ua = np.array(u)
        for _ in range(20):
            joint_step.joint_step(plain, u, e, c, h)
            compiled(arr, ua, e, ca, h)
        assert arr.tolist() == plain


def test_kernel_choice_is_reported() -> None:
    """KERNEL names the step in use, and `vector` gives the kind that step takes."""
    assert joint_step.KERNEL in {"numba", "python", "mypyc"}
    assert (joint_step.KERNEL == "mypyc") == joint_step.MYPYC
    v = joint_step.vector(3)
    assert isinstance(v, np.ndarray if joint_step.KERNEL == "numba" else list)
    assert list(v) == [0.0, 0.0, 0.0]


def test_a_mypyc_build_runs_its_own_step_whatever_the_setting(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """Compiled by mypyc, the module's step is the kernel: auto and python take it without
    importing numba, numba warns (it cannot recompile machine code), a bad value still fails."""
    import warnings

    monkeypatch.setattr(joint_step, "MYPYC", True)
    monkeypatch.setitem(sys.modules, "numba", None)  # an import of numba would fail
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert joint_step._compile("auto") == (joint_step.joint_step, "mypyc")
        assert joint_step._compile("python") == (joint_step.joint_step, "mypyc")
    with pytest.warns(UserWarning, match="compiled the joint step with mypyc"):
        assert joint_step._compile("numba") == (joint_step.joint_step, "mypyc")
    with pytest.raises(KernelChoiceError, match="ROBODOC_EMU_KERNEL='fortran'"):
        joint_step._compile("fortran")


@_NUMBA_SOURCE
def test_kernel_setting(monkeypatch: pytest.MonkeyPatch) -> None:
    """ROBODOC_EMU_KERNEL: python forces the plain step; auto compiles when numba imports and
    falls back silently when it does not; numba without numba warns; anything else is an error."""
    import warnings

    assert joint_step._compile("python") == (joint_step.joint_step, "python")
    assert joint_step._compile("Python")[1] == "python"
    monkeypatch.setitem(sys.modules, "numba", None)  # import numba -> ImportError
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert joint_step._compile("auto") == (joint_step.joint_step, "python")
    with pytest.warns(UserWarning, match="numba is not installed"):
        assert joint_step._compile("numba")[1] == "python"
    with pytest.raises(KernelChoiceError, match="ROBODOC_EMU_KERNEL='fortran'"):
        joint_step._compile("fortran")
    monkeypatch.undo()
    pytest.importorskip("numba")
    step, name = joint_step._compile("auto")
    assert name == "numba" and step is not joint_step.joint_step


@_NUMBA_SOURCE
def test_the_compiled_step_is_cached_in_the_user_cache_not_beside_the_module(tmp_path) -> None:
    """numba's cache files beside `plant/joint_step.py` would survive `pip uninstall` and
    leave a `plant` directory in site-packages that shadows a later editable install (the
    README's two commands in a row broke the command line): the cache goes to
    $XDG_CACHE_HOME/robodoc-emulator/numba instead."""
    pytest.importorskip("numba")
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env.update(XDG_CACHE_HOME=str(tmp_path), ROBODOC_EMU_KERNEL="numba")
    code = ("from plant import joint_step as j; import numpy as np; "
            "j.step(np.zeros(20), np.zeros(10), np.zeros(5), np.ones(j.N_CONST), 1e-3)")
    subprocess.run([sys.executable, "-c", code], env=env, check=True, cwd=ROOT)
    cached = list((tmp_path / "robodoc-emulator" / "numba").rglob("*joint_step*.nbi"))
    assert cached, sorted(p.name for p in tmp_path.rglob("*"))
