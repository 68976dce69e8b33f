"""Campaign robustness: a killed campaign resumes to the same results, a killed worker loses
nothing, Dask gives the same results as local processes."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

from harness.campaign.plan import load
from harness.campaign.results import RESULTS, TIMINGS, read_results
from harness.campaign.runner import run_campaign
from harness.faults import REGISTRY, register
from harness.faults.base import Fault, param

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
CAMPAIGN = """
name = "robust"
scenario = "jog"
triggers = ["phase=jog_out+0.3"]
[[faults]]
type = "encoder.offset"
grid = { counts = [300, 3000] }
[[faults]]
type = "board.halt"
[[faults]]
type = "can.drop"
params = { sender = "SP" }
[[faults]]
type = "relay.welded"
"""


def _sorted_lines(out: Path) -> list[str]:
    return sorted((out / RESULTS).read_text().splitlines())


@pytest.fixture(scope="module")
def campaign_file(tmp_path_factory) -> Path:
    f = tmp_path_factory.mktemp("robust") / "robust.toml"
    f.write_text(CAMPAIGN)
    return f


@pytest.fixture(scope="module")
def reference(campaign_file, tmp_path_factory) -> list[str]:
    """The uninterrupted campaign on local processes."""
    out = tmp_path_factory.mktemp("reference")
    run_campaign(load(campaign_file), out, workers=2, progress=False)
    lines = _sorted_lines(out)
    assert len(lines) == len(load(campaign_file).runs)
    return lines


def _lines_now(path: Path) -> int:
    try:
        return path.read_bytes().count(b"\n")
    except FileNotFoundError:
        return 0


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL])
def test_killed_campaign_resumes_to_the_uninterrupted_results(campaign_file, reference,
                                                             tmp_path, sig):
    # On a loaded machine this process can be descheduled while the workers finish every run,
    # so the signal may come after the last result (or after the campaign ended, exit 0):
    # that attempt interrupted nothing and is started again in a fresh directory.
    for attempt in range(3):
        out = tmp_path / f"out{attempt}"
        proc = subprocess.Popen([sys.executable, "-m", "harness", "campaign",
                                 str(campaign_file), "--out", str(out), "--workers", "2",
                                 "--no-progress"],
                                cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        deadline = time.monotonic() + 300
        while _lines_now(out / RESULTS) < 2 and time.monotonic() < deadline:
            time.sleep(0.05)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
        if proc.returncode != 0 and _lines_now(out / RESULTS) < len(reference):
            break
    assert proc.returncode == (130 if sig == signal.SIGINT else -signal.SIGKILL), err
    if sig == signal.SIGINT:
        assert b"Traceback" not in err
    done = _lines_now(out / RESULTS)
    assert 2 <= done < len(reference)  # killed midway, nothing lost so far
    run_campaign(load(campaign_file), out, workers=2, resume=True, progress=False)
    assert _sorted_lines(out) == reference


@dataclass(frozen=True)
class _KillWorker(Fault):
    """Test fault: SIGKILLs the process running the run (the first `times` attempts)."""

    name = "test.kill_worker"
    summary = "kills its worker"
    marker: str = param("", "file counting the kills")
    times: int = param(1, "attempts killed")

    def start(self, ctx):
        m = Path(self.marker)
        kills = int(m.read_text()) if m.exists() else 0
        if kills < self.times:
            m.write_text(str(kills + 1))
            os.kill(os.getpid(), signal.SIGKILL)
        return lambda: None


def test_a_worker_killed_mid_run_is_retried_once_then_recorded(campaign_file, reference,
                                                               tmp_path):
    once, always = tmp_path / "once", tmp_path / "always"
    f = tmp_path / "kill.toml"
    f.write_text(CAMPAIGN + f"""
[[faults]]
type = "test.kill_worker"
grid = {{ marker = ["{once}"], times = [1] }}
[[faults]]
type = "test.kill_worker"
grid = {{ marker = ["{always}"], times = [9] }}
""")
    register(_KillWorker)  # local workers are forked from this process: they know it
    try:
        out = tmp_path / "out"
        planned = len(load(f).runs)
        run_campaign(load(f), out, workers=2, progress=False)
    finally:
        REGISTRY.pop("test.kill_worker", None)
    lines, _ = read_results(out / RESULTS)
    kill = {ln["faults"][0]: ln for ln in lines if ln["fault_type"] == "test.kill_worker"}
    others = sorted(json.dumps(ln, sort_keys=True) for ln in lines
                    if ln["fault_type"] != "test.kill_worker")
    assert others == reference  # no completed result lost, none changed
    assert once.read_text() == "1" and always.read_text() == "2"  # one retry each
    (ok,) = [ln for spec, ln in kill.items() if str(once) in spec]
    (dead,) = [ln for spec, ln in kill.items() if str(always) in spec]
    assert ok["outcome"] != "harness_error"  # the retry ran it to its end
    assert dead["outcome"] == "harness_error"
    assert "died" in dead["reason"] and "retried once" in dead["reason"]
    assert len(lines) == planned


@pytest.fixture(scope="module")
def dask_cluster():
    distributed = pytest.importorskip("distributed")
    import dask

    # The scheduler reruns a task whose worker died (allowed-failures) before it reports it
    # lost to the runner, which then retries it once more.
    with dask.config.set({"distributed.scheduler.allowed-failures": 1}):
        cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                           dashboard_address=None)
        client = distributed.Client(cluster)
        yield cluster, client
        client.close()
        cluster.close()


def test_dask_local_cluster_gives_the_same_results_as_local_processes(
        campaign_file, reference, dask_cluster, tmp_path):
    cluster, _ = dask_cluster
    run_campaign(load(campaign_file), tmp_path, scheduler=cluster.scheduler_address,
                 progress=False)
    assert _sorted_lines(tmp_path) == reference


def test_a_dask_worker_killed_mid_run_loses_nothing(campaign_file, reference, dask_cluster,
                                                    tmp_path):
    cluster, client = dask_cluster
    pids = list(client.run(os.getpid).values())

    def killer() -> None:  # once the golden run is in, the fault runs are on both workers
        deadline = time.monotonic() + 300
        while _lines_now(tmp_path / RESULTS) < 1 and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.5)
        os.kill(pids[0], signal.SIGKILL)

    t = threading.Thread(target=killer)
    t.start()
    run_campaign(load(campaign_file), tmp_path, scheduler=cluster.scheduler_address,
                 progress=False)
    t.join()
    assert _sorted_lines(tmp_path) == reference
    timings = [json.loads(ln) for ln in (tmp_path / TIMINGS).read_text().splitlines()]
    assert len(timings) == len(reference)
