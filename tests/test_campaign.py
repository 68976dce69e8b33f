"""Campaigns: the plan, bad files, results run by run, golden divergence, replay, resume."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from harness.campaign.plan import load
from harness.campaign.results import RESULTS, read_results
from harness.faults import REGISTRY, register
from harness.faults.base import Fault
from tests.test_cli import run_cli

TINY = """
name = "tiny"
scenario = "jog"
seeds = [0]
triggers = ["phase=jog_out+0.3"]
[[faults]]
type = "encoder.offset"
grid = { counts = [300, 3000] }
[[faults]]
type = "board.halt"
params = { board = "ACC1" }
triggers = ["phase=jog_back"]
"""


def _write(tmp_path: Path, text: str, name: str = "c.toml") -> Path:
    f = tmp_path / name
    f.write_text(text)
    return f


def test_plan_is_the_product_of_scenarios_faults_grids_triggers_seeds(tmp_path):
    f = _write(tmp_path, """
scenarios = ["jog", "move"]
seeds = { start = 4, count = 3 }
triggers = ["t=1.0", "phase=boot"]
[[faults]]
type = "encoder.offset"
grid = { counts = [1, 2, 3], which = ["primary", "redundant"] }
[[faults]]
type = "adc.noise"
random = { n = 4, std_v = [0.1, 0.2] }
triggers = ["frame=0x080#3"]
""")
    c = load(f)
    goldens = [r for r in c.runs if r.golden_id is None]
    assert len(goldens) == 2 * 3
    assert len(c.runs) == 2 * 3 * (1 + 3 * 2 * 2 + 4 * 1)
    assert c.runs[: len(goldens)] == tuple(goldens)  # golden runs first
    assert len({r.run_id for r in c.runs}) == len(c.runs)
    noise = [float(r.spec.faults[0].split("std_v=")[1].split("@")[0]) for r in c.runs
             if r.fault_type == "adc.noise"]
    assert all(0.1 <= v <= 0.2 for v in noise) and len(set(noise)) == 4
    assert load(f).runs == c.runs  # ids and samples are stable


@pytest.mark.parametrize("text,needle", [
    ("scenario = 'jog'\ncolour = 1\n", "unknown key 'colour'"),
    ("scenario = 'jog'\n[[faults]]\ntype = 'no.such'\ntriggers = ['t=1']\n",
     "faults[0].type: unknown fault 'no.such'"),
    ("scenario = 'jog'\n[[faults]]\ntype = 'encoder.offset'\nparams = {counts = 'x'}\n"
     "triggers = ['t=1']\n", "encoder.offset.counts"),
    ("scenario = 'jog'\n[[faults]]\ntype = 'encoder.offset'\ngrid = {counts = []}\n"
     "triggers = ['t=1']\n", "faults[0].grid.counts: empty grid"),
    ("scenario = 'jog'\n[[faults]]\ntype = 'relay.welded'\ntriggers = ['t=99']\n",
     "after the end"),
    ("scenario = 'jog'\n[[faults]]\ntype = 'relay.welded'\ntriggers = ['phase=lines']\n",
     "no phase 'lines'"),
    ("scenario = 'jog'\n[[faults]]\ntype = 'relay.welded'\n", "faults[0].triggers"),
    ("scenario = 'jog'\nseeds = []\n[[faults]]\ntype = 'relay.welded'\ntriggers = ['t=1']\n",
     "seeds"),
    ("scenario = 'nope'\n[[faults]]\ntype = 'relay.welded'\ntriggers = ['t=1']\n",
     "unknown scenario 'nope'"),
    ("scenario = 'jog'\n[set]\n'bus.bitrat' = 1\n[[faults]]\ntype = 'relay.welded'\n"
     "triggers = ['t=1']\n", "bitrat"),
    ("scenario = 'jog'\n", "faults"),
    ("scenario = 'jog\n", "not valid TOML"),
    ("scenario = 'jog'\n[[faults]]\ntype = 'relay.welded'\ntriggers = ['t=1', 't=1.0']\n",
     "same run twice"),
])
def test_bad_campaign_file_is_one_line_exit_2(capsys, tmp_path, text, needle):
    rc, out, err = run_cli(capsys, "campaign", str(_write(tmp_path, text)), "--dry-run")
    assert rc == 2, err
    assert needle in err and "Traceback" not in err + out
    assert len(err.strip().splitlines()) == 1


def test_dry_run_lists_the_plan_and_runs_nothing(capsys, tmp_path):
    f = _write(tmp_path, TINY)
    rc, out, _ = run_cli(capsys, "campaign", str(f), "--dry-run", "--limit", "2",
                         "--out", str(tmp_path / "o"))
    assert rc == 0
    lines = [json.loads(ln) for ln in out.splitlines()]
    assert [ln["run_id"] for ln in lines] == [r.run_id for r in load(f).runs[:2]]
    assert not (tmp_path / "o").exists()


@pytest.fixture(scope="module")
def tiny_campaign(tmp_path_factory):
    d = tmp_path_factory.mktemp("tiny")
    f = _write(d, TINY)
    from harness.cli import main

    rc = main(["campaign", str(f), "--out", str(d / "out"), "--workers", "2",
               "--no-progress"])
    return f, d / "out", rc


def test_every_run_is_classified_and_golden_runs_go_first(tiny_campaign):
    f, out, rc = tiny_campaign
    assert rc == 0
    lines, partial = read_results(out / RESULTS)
    assert partial == 0
    assert sorted(ln["run_id"] for ln in lines) == sorted(r.run_id for r in load(f).runs)
    assert lines[0]["golden"]  # the fault runs wait for their golden run
    for ln in lines:
        assert ln["outcome"] in ("completed", "paused_recovered", "safe_stop", "hazard")
        if ln["outcome"] == "hazard":
            assert ln["reason"]
    for name in ("summary.csv", "summary.png", "summary.txt"):
        assert (out / name).stat().st_size > 0


def test_divergence_from_the_golden_trace_never_precedes_the_fault(tiny_campaign):
    f, out, _ = tiny_campaign
    lines, _ = read_results(out / RESULTS)
    golden = next(ln for ln in lines if ln["golden"])
    assert golden["divergence_s"] is None
    for ln in lines:
        if ln["golden"]:
            continue
        assert ln["injected_at_s"] is not None
        if ln["trace_sha256"] == golden["trace_sha256"]:
            assert ln["divergence_s"] is None
        else:
            assert ln["divergence_s"] >= ln["injected_at_s"] - 1e-9
    # A halted ACC stops talking: its trace must differ from the golden one.
    halt = next(ln for ln in lines if ln["fault_type"] == "board.halt")
    assert halt["divergence_s"] is not None and halt["detection_latency_s"] > 0


def test_replay_from_a_results_line_gives_the_same_trace_bytes(capsys, tiny_campaign,
                                                               tmp_path):
    f, out, _ = tiny_campaign
    lines, _ = read_results(out / RESULTS)
    line = next(ln for ln in lines if ln["fault_type"] == "encoder.offset")
    rc, stdout, _ = run_cli(capsys, "campaign", str(f), "--out", str(out), "--replay",
                            line["run_id"])
    assert rc == 0 and "same trace bytes" in stdout
    replay = out / "replay" / line["run_id"] / "trace.log"
    # `run` with the line's seed and faults writes the same bytes too.
    args = ["run", line["scenario"], "--seed", str(line["seed"]), "--out", str(tmp_path)]
    for spec in line["faults"]:
        args += ["--fault", spec]
    run_cli(capsys, *args)
    assert (tmp_path / "trace.log").read_bytes() == replay.read_bytes()


def test_resume_of_a_finished_campaign_runs_nothing_and_rerun_needs_resume(capsys,
                                                                           tiny_campaign):
    f, out, _ = tiny_campaign
    before = (out / RESULTS).read_bytes()
    rc, stdout, err = run_cli(capsys, "campaign", str(f), "--out", str(out), "--resume",
                              "--no-progress")
    assert rc == 0 and (out / RESULTS).read_bytes() == before
    rc, _, err = run_cli(capsys, "campaign", str(f), "--out", str(out), "--no-progress")
    assert rc == 2 and "--resume" in err


def test_a_partial_last_line_is_cut_off_and_its_run_redone(capsys, tiny_campaign, tmp_path):
    f, out, _ = tiny_campaign
    lines = (out / RESULTS).read_bytes().splitlines(keepends=True)
    work = tmp_path / "o"
    work.mkdir()
    for sub in ("golden",):
        import shutil

        shutil.copytree(out / sub, work / sub)
    # A crash while writing the last line: half of it is on disk, no newline.
    (work / RESULTS).write_bytes(b"".join(lines[:-1]) + lines[-1][:37])
    rc, _, err = run_cli(capsys, "campaign", str(f), "--out", str(work), "--resume",
                         "--no-progress", "--workers", "1")
    assert rc == 0 and "partial last line" in err
    redone = (work / RESULTS).read_bytes().splitlines(keepends=True)
    assert sorted(redone) == sorted(lines)


class _Explode(Fault):
    """Test fault: the emulator raises when it acts."""

    name = "test.explode"
    summary = "raises inside the emulator"

    def start(self, ctx):
        def boom(_ev):
            raise RuntimeError("emulator fell over")

        ev = ctx.system.env.timeout(1000)
        ev.callbacks.append(boom)
        return lambda: None


def test_a_run_raising_in_the_emulator_is_a_harness_error_and_the_campaign_goes_on(
        capsys, tmp_path):
    register(_Explode)  # before the file is checked: the parent knows the type
    f = _write(tmp_path, """
scenario = "jog"
triggers = ["phase=jog_out"]
[[faults]]
type = "test.explode"
[[faults]]
type = "relay.welded"
""")
    register(_Explode)  # local workers are forked: they know it too
    try:
        rc, _, _ = run_cli(capsys, "campaign", str(f), "--out", str(tmp_path / "o"),
                           "--workers", "2", "--no-progress")
    finally:
        REGISTRY.pop("test.explode", None)
    lines, _ = read_results(tmp_path / "o" / RESULTS)
    by_type = {ln["fault_type"] or "golden": ln for ln in lines}
    assert set(by_type) == {"golden", "test.explode", "relay.welded"}
    boom = by_type["test.explode"]
    assert boom["outcome"] == "harness_error" and "emulator fell over" in boom["reason"]
    assert "Traceback" in boom["traceback"] and "boom" in boom["traceback"]
    assert by_type["relay.welded"]["outcome"] != "harness_error"
    assert rc == 1  # a harness error is reported in the exit status
