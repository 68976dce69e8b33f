"""Study files: the shipped example expands to its grid, bad files are refused naming the key,
and the stability onset is the first point over the limit."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from harness.errors import UsageError
from harness.jitter.results import PointResult, onset
from harness.jitter.study import load

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "jitter" / "rt-jitter.toml"


def test_shipped_example_expands_to_points_times_seeds():
    """Every value of the sweep x every seed, each run carrying its value and [set]."""
    st = load(EXAMPLE)
    (sw,) = st.sweeps
    assert len(st.points) == len(sw.values)
    runs = [r for p in st.points for r in p.runs]
    assert len(runs) == len(sw.values) * len(st.seeds)
    assert len({r.run_id for r in runs}) == len(runs)
    for p in st.points:
        for r, seed in zip(p.runs, st.seeds, strict=True):
            ov = dict(r.spec.overrides)
            assert r.spec.seed == seed and ov[sw.key] == p.values[0]
            assert ov["pc.rt.latency_model"] == "uniform"


def test_two_sweeps_make_a_grid(tmp_path: Path):
    text = EXAMPLE.read_text() + ('\n[[sweep]]\nkey = "scenario.gain_m_s_per_n"\n'
                                  'values = [2e-5, 4e-5]\n')
    (tmp_path / "g.toml").write_text(text)
    st = load(tmp_path / "g.toml")
    assert len(st.points) == 2 * len(st.sweeps[0].values)
    assert {p.values[1] for p in st.points} == {2e-5, 4e-5}


@pytest.mark.parametrize("edit, key", [
    (lambda t: t.replace('scenario = "contact-hold"', 'scenario = "nope"'), "scenario"),
    (lambda t: t.replace("values = [", "values = ['a', "), "values"),
    (lambda t: t.replace('"pc.rt.latency_model" = "uniform"', '"pc.rt.latency_model" = "x"'),
     "pc.rt.latency_model"),
    (lambda t: t + "\nbogus = 1\n", "bogus"),
])
def test_bad_study_files_name_the_key(tmp_path: Path, edit, key):
    (tmp_path / "b.toml").write_text(edit(EXAMPLE.read_text()))
    with pytest.raises(UsageError, match=key):
        load(tmp_path / "b.toml")


def test_onset_is_the_first_point_over_the_limit():
    """Seed-mean force oscillation RMS against the limit, in sweep order."""
    st = load(EXAMPLE)
    lim = st.unstable_rms_n
    assert lim is not None and len(st.points) >= 4
    # the dip after the first crossing must not matter
    rms = [0.1 * lim, 0.3 * lim, 1.4 * lim, 0.8 * lim] + [3.0 * lim] * (len(st.points) - 4)
    res = [PointResult(p, tuple({"run_id": r.run_id, "outcome": "completed",
                                 "metrics": {"force_osc_rms_n": v}} for r in p.runs),
                       np.zeros(0)) for p, v in zip(st.points, rms, strict=True)]
    (o,) = onset(st, res)
    assert o["pc.rt.latency_width_ns"] == st.points[2].values[0]
