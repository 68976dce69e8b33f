"""Where a campaign's runs execute: local worker processes or a Dask distributed cluster.

Both offer the same two calls to the runner (`submit(task)` and `wait()`, which yields
finished `(task, outcome)` pairs), so everything else (the plan, resuming, retrying, the
results file, the progress bar) is one code path.  An outcome is `(line, wall_s)` from
`run_task`, or a `WorkerLost` when the process running the task died (killed, out of memory).
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
from collections.abc import Iterator
from dataclasses import dataclass
from multiprocessing.connection import Connection, wait
from typing import Any

from harness.campaign.task import Task, run_task
from harness.errors import UsageError


@dataclass(frozen=True)
class WorkerLost:
    """The worker running a task died before returning its result."""

    reason: str


def _worker_main(conn: Connection) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides about Ctrl-C
    while True:
        try:
            task = conn.recv()
        except EOFError:
            return
        if task is None:
            return
        conn.send(run_task(task))


class LocalPool:
    """`workers` long-lived processes, one task each at a time, so a dead worker's task is
    known exactly (it is reported lost; the others go on) and the worker is replaced."""

    def __init__(self, workers: int) -> None:
        # fork: workers start at once and see what the parent registered (plug-in scenarios
        # and faults); spawn where fork does not exist.
        self._ctx = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
        self.workers = workers
        self._procs: dict[Connection, Any] = {}
        self._idle: list[Connection] = []
        self._busy: dict[Connection, Task] = {}
        for _ in range(workers):
            self._idle.append(self._spawn())

    def _spawn(self) -> Connection:
        parent, child = self._ctx.Pipe()
        proc = self._ctx.Process(target=_worker_main, args=(child,), daemon=True)
        proc.start()
        child.close()
        self._procs[parent] = proc
        return parent

    @property
    def free(self) -> int:
        return len(self._idle)

    def pids(self) -> list[int]:
        """Process ids of the workers running a task now."""
        return [self._procs[c].pid for c in self._busy]

    def submit(self, task: Task) -> None:
        conn = self._idle.pop()
        conn.send(task)
        self._busy[conn] = task

    def wait(self) -> Iterator[tuple[Task, Any]]:
        """Block until at least one task finished or was lost; yield those."""
        if not self._busy:
            return
        sentinels = {self._procs[c].sentinel: c for c in self._busy}
        ready = wait([*self._busy, *sentinels])
        done: dict[Connection, Any] = {}
        for r in ready:
            conn = sentinels.get(r, r)
            if conn in done:
                continue
            try:
                done[conn] = conn.recv() if conn.poll() else None
            except (EOFError, OSError):
                done[conn] = None
            if done[conn] is None:
                proc = self._procs.pop(conn)
                proc.join(1.0)
                done[conn] = WorkerLost(f"worker process {proc.pid} died "
                                        f"(exit code {proc.exitcode}) while running the task")
        for conn, outcome in done.items():
            task = self._busy.pop(conn)
            if isinstance(outcome, WorkerLost):
                conn.close()
                self._idle.append(self._spawn())
            else:
                self._idle.append(conn)
            yield task, outcome

    def close(self) -> None:
        for conn in self._procs:
            try:
                conn.send(None)
            except OSError:
                pass
        for proc in self._procs.values():
            proc.join(2.0)
            if proc.is_alive():
                proc.kill()
                proc.join()
        self._procs.clear()
        self._idle.clear()
        self._busy.clear()

    def terminate(self) -> None:
        """Stop now (Ctrl-C): the running tasks are abandoned, their results never written."""
        for proc in self._procs.values():
            proc.kill()
            proc.join()
        self._procs.clear()
        self._idle.clear()
        self._busy.clear()


class DaskPool:
    """Tasks on a Dask distributed cluster (`pip install '.[dask]'`).

    The scheduler may already retry a task whose worker died (its `allowed-failures`
    setting); when it gives up (`KilledWorker`) the task is reported lost here."""

    def __init__(self, address: str, workers_hint: int | None = None) -> None:
        try:
            from distributed import Client, as_completed
        except ImportError:
            raise UsageError("--scheduler needs Dask: pip install 'robodoc-emulator[dask]'") \
                from None
        try:
            self._client = Client(address, timeout=10)
        except (OSError, TimeoutError, ValueError) as exc:
            raise UsageError(f"--scheduler {address}: cannot connect: {exc}") from None
        n = len(self._client.scheduler_info().get("workers", {}))
        self.workers = workers_hint or max(1, sum(
            w.get("nthreads", 1) for w in self._client.scheduler_info()["workers"].values())
            if n else 1)
        self._ac = as_completed()
        self._tasks: dict[str, Task] = {}

    @property
    def free(self) -> int:
        return max(0, 2 * self.workers - len(self._tasks))  # keep every worker fed

    def pids(self) -> list[int]:
        return []

    def submit(self, task: Task) -> None:
        key = f"{task.run_id}-a{task.attempt}"
        fut = self._client.submit(run_task, task, key=key, pure=False, retries=0)
        self._tasks[fut.key] = task
        self._ac.add(fut)

    def wait(self) -> Iterator[tuple[Task, Any]]:
        if not self._tasks:
            return
        fut = next(self._ac)
        task = self._tasks.pop(fut.key)
        if fut.status == "finished":
            yield task, fut.result()
        else:
            exc = fut.exception()
            yield task, WorkerLost(f"Dask: {type(exc).__name__}: {exc}")
        fut.release()

    def close(self) -> None:
        self._client.close()

    def terminate(self) -> None:
        for key in list(self._tasks):
            self._client.cancel(key)
        self._client.close()


def make_pool(workers: int | None, scheduler: str | None) -> LocalPool | DaskPool:
    if scheduler:
        return DaskPool(scheduler, workers)
    n = workers or os.cpu_count() or 1
    return LocalPool(n)
