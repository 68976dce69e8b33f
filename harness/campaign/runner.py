"""The campaign runner: one code path for local processes and Dask.

Golden runs go first; a fault run starts once its golden run has finished (its trace is the
reference for the divergence instant).  Each finished run's line is appended to results.jsonl
at once.  A run whose worker died is run once more; if its worker dies again the run is
recorded as `harness_error` with the reason.  `--resume` skips every run already in the file
(after cutting off a partial last line), so an interrupted campaign finishes without
repeating or duplicating a run.
"""

from __future__ import annotations

import sys
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tqdm import tqdm

from harness.campaign.executors import WorkerLost, make_pool
from harness.campaign.plan import Campaign, PlannedRun
from harness.campaign.results import RESULTS, ResultWriter, read_results
from harness.campaign.task import Task, harness_error_line
from harness.errors import UsageError

MAX_ATTEMPTS = 2  # a run whose worker died is retried once


@dataclass(frozen=True)
class CampaignRun:
    """What one invocation did."""

    planned: int
    skipped: int  # already in results.jsonl
    ran: int
    wall_s: float
    workers: int
    repaired_bytes: int


def select(campaign: Campaign, limit: int | None) -> tuple[PlannedRun, ...]:
    """The first `limit` runs of the plan (all with None)."""
    if limit is not None and limit < 1:
        raise UsageError("--limit must be at least 1")
    return campaign.runs[:limit] if limit else campaign.runs


def run_campaign(campaign: Campaign, out_dir: Path, workers: int | None = None,
                 scheduler: str | None = None, resume: bool = False, limit: int | None = None,
                 progress: bool = True) -> CampaignRun:
    """Run the plan (or what is left of it with `resume`) and append results to out_dir."""
    plan = select(campaign, limit)
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / RESULTS
    if path.exists() and path.stat().st_size and not resume:
        raise UsageError(f"{path} exists: add --resume to finish that campaign, or choose "
                         "another --out")
    lines, repaired = read_results(path, repair=True)
    if repaired:
        print(f"campaign: cut a partial last line ({repaired} bytes) off {path}; that run is "
              "run again", file=sys.stderr)
    done = {ln["run_id"] for ln in lines}
    todo = deque(r for r in plan if r.run_id not in done)
    skipped = len(plan) - len(todo)
    if not todo:
        return CampaignRun(len(plan), skipped, 0, 0.0, 0, repaired)
    finished = set(done)
    t0 = time.perf_counter()
    pool = make_pool(workers, scheduler)
    writer = ResultWriter(out_dir)
    bar = tqdm(total=len(plan), initial=skipped, unit="run", disable=not progress,
               desc=campaign.name, file=sys.stderr)
    ran = 0
    retries: deque[Task] = deque()
    running: set[str] = set()
    try:
        while todo or retries or running:
            while pool.free and (retries or _ready(todo, finished)):
                if retries:
                    task = retries.popleft()
                else:
                    r = todo.popleft()
                    task = Task(r.run_id, r.spec, r.golden_id, str(out_dir))
                pool.submit(task)
                running.add(task.run_id)
            for task, outcome in pool.wait():
                running.discard(task.run_id)
                if isinstance(outcome, WorkerLost):
                    if task.attempt < MAX_ATTEMPTS:
                        retries.append(Task(task.run_id, task.spec, task.golden_id,
                                            task.out_dir, task.attempt + 1))
                        running.add(task.run_id)  # still owed: keeps the loop waiting for it
                        continue
                    line = harness_error_line(task, f"{outcome.reason}; it had been retried "
                                                    f"once after its worker died the first time")
                    wall = None
                else:
                    line, wall = outcome
                writer.append(line, wall)
                finished.add(task.run_id)
                ran += 1
                bar.update(1)
                bar.set_postfix_str(f"{line['run_id']}: {line['outcome']}", refresh=False)
    except BaseException:
        pool.terminate()
        raise
    else:
        pool.close()
    finally:
        writer.close()
        bar.close()
    return CampaignRun(len(plan), skipped, ran, time.perf_counter() - t0, pool.workers, repaired)


def _ready(todo: deque[PlannedRun], finished: set[str]) -> bool:
    """Bring the first run whose golden run has finished (or that is a golden run) to the
    front of `todo`; False if there is none yet."""
    for i, r in enumerate(todo):
        if r.golden_id is None or r.golden_id in finished:
            if i:
                del todo[i]
                todo.appendleft(r)
            return True
    return False


def plan_lines(campaign: Campaign, limit: int | None) -> list[dict[str, Any]]:
    """--dry-run: the plan as lines."""
    return [{"run_id": r.run_id, "scenario": r.spec.scenario, "seed": r.spec.seed,
             "faults": list(r.spec.faults), "golden": r.golden_id}
            for r in select(campaign, limit)]
