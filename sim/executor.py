"""One way to run independent jobs: in this process, on threads or on local worker processes.

A job is a picklable callable `job(report) -> result`; `report(fraction)` tells how far it is (0..1) and
raises `Cancelled` once the run is being cancelled, so a job stops at its next report.  A job may carry
a `cost` (relative work, default 1) that weights its share of the progress.  `Executor.map(jobs)`
returns the results in job order, whatever ran where; callers (the sweep, studies, the tuner) only
ever see this interface, and a job never starts an executor of its own (no nested pools).

Backends: `Inline` (this thread, one job after another), `Threads` (jobs that release the GIL, such as
the compiled kernel: no start-up, results shared in memory) and `Processes` (the numpy loop, which
holds the GIL: spawned interpreters, jobs and results pickled).  A cluster backend (Dask) is another
class with the same `map`.
"""

from __future__ import annotations

import multiprocessing
import os
import threading
from concurrent.futures import FIRST_EXCEPTION, ProcessPoolExecutor, ThreadPoolExecutor, wait
from typing import Any, Callable, Protocol, Sequence

Progress = Callable[[float], None]


class Cancelled(Exception):
    """The run is being cancelled (Ctrl-C): a job's report() raises it so the job stops."""


class Job(Protocol):
    def __call__(self, report: Progress) -> Any: ...


class Executor(Protocol):
    workers: int

    def map(self, jobs: Sequence[Job], progress: Progress | None = None) -> list: ...


def machine_workers() -> int:
    """The cores this process may run on (the default --workers)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


class _Tracker:
    """Progress of many jobs as one fraction (weighted by their cost), and the cancel flag."""

    def __init__(self, jobs: Sequence[Job], progress: Progress | None):
        self.costs = [float(getattr(j, "cost", 1.0)) for j in jobs]
        self.total = sum(self.costs) or 1.0
        self.done = [0.0] * len(jobs)
        self.progress = progress
        self.cancelled = threading.Event()
        self.lock = threading.Lock()

    def reporter(self, i: int) -> Progress:
        def report(fraction: float) -> None:
            if self.cancelled.is_set():
                raise Cancelled("the run was cancelled")
            self.set(i, fraction)

        return report

    def set(self, i: int, fraction: float) -> None:
        if self.progress is None:
            return
        with self.lock:
            self.done[i] = min(max(float(fraction), 0.0), 1.0)
            self.progress(sum(c * f for c, f in zip(self.costs, self.done)) / self.total)


class Inline:
    """Jobs one after another in the calling thread."""

    workers = 1

    def map(self, jobs: Sequence[Job], progress: Progress | None = None) -> list:
        tracker = _Tracker(jobs, progress)
        out = []
        for i, job in enumerate(jobs):
            out.append(job(tracker.reporter(i)))
            tracker.set(i, 1.0)
        return out


class Threads:
    """Jobs on up to `workers` threads of this process: for jobs that release the GIL."""

    def __init__(self, workers: int):
        self.workers = max(int(workers), 1)

    def map(self, jobs: Sequence[Job], progress: Progress | None = None) -> list:
        tracker = _Tracker(jobs, progress)
        with ThreadPoolExecutor(max_workers=min(self.workers, max(len(jobs), 1))) as pool:
            futures = [pool.submit(job, tracker.reporter(i)) for i, job in enumerate(jobs)]
            return _collect(futures, tracker)


class Processes:
    """Jobs on up to `workers` spawned worker processes: for jobs that hold the GIL.  Progress moves as
    jobs finish."""

    def __init__(self, workers: int):
        self.workers = max(int(workers), 1)

    def map(self, jobs: Sequence[Job], progress: Progress | None = None) -> list:
        tracker = _Tracker(jobs, progress)
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=min(self.workers, max(len(jobs), 1)), mp_context=context) as pool:
            futures = [pool.submit(job, _quiet) for job in jobs]
            return _collect(futures, tracker)


def _quiet(fraction: float) -> None:
    """A worker process's report(): progress shows when its job returns."""


def _collect(futures, tracker: _Tracker) -> list:
    """The futures' results in order; the first failure cancels the rest and is raised, and so is Ctrl-C
    (after the running jobs have stopped at their next report)."""
    pending = set(futures)
    try:
        while pending:
            finished, pending = wait(pending, timeout=0.2, return_when=FIRST_EXCEPTION)
            for f in finished:
                if f.exception() is not None:
                    raise f.exception()
                tracker.set(futures.index(f), 1.0)
    except BaseException:
        tracker.cancelled.set()
        for f in futures:
            f.cancel()
        wait(futures)
        raise
    return [f.result() for f in futures]


def local_executor(workers: int | None = None, threads: bool = True) -> Executor:
    """The executor for `workers` (default: the machine's cores) on this machine: inline for one,
    else threads (jobs that release the GIL) or processes."""
    n = machine_workers() if workers is None else int(workers)
    if n < 1:
        raise ValueError(f"workers: expected at least 1, got {workers!r}")
    if n == 1:
        return Inline()
    return Threads(n) if threads else Processes(n)
