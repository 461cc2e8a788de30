"""One way to run independent jobs: in this process, on threads or on local worker processes.

A job is a picklable callable `job(report) -> result`; `report(fraction)` tells how far it is (0..1) and
raises `Cancelled` once the run is being cancelled, so a job stops at its next report.  A job may carry
a `cost` (relative work, default 1) that weights its share of the progress.  `Executor.map(jobs)`
returns the results in job order, whatever ran where; callers (the sweep, studies, the tuner) only
ever see this interface, and a job never starts an executor of its own (no nested pools).

Backends: `Inline` (this thread, one job after another), `Threads` (jobs that release the GIL, such as
the compiled kernel: no start-up, results shared in memory), `Processes` (the numpy loop, which
holds the GIL: spawned interpreters, jobs and results pickled) and `Dask` (a dask.distributed cluster at
a scheduler's address: the same picklable jobs on its workers; dask is imported only when one is asked
for, `cluster_executor`).

`Executor.stream(jobs)` is the other way to run them, for studies whose jobs are independent results:
it yields an `Outcome` (job index, result or the error it raised) as each job finishes, in the order
they finish, and a job that raises does not stop the others.  Ctrl-C (KeyboardInterrupt) still stops
everything: the jobs not started are cancelled and it is raised.
"""

from __future__ import annotations

import multiprocessing
import os
import threading
import time
from concurrent.futures import FIRST_COMPLETED, FIRST_EXCEPTION, ProcessPoolExecutor, ThreadPoolExecutor, wait
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Callable, Iterator, Protocol, Sequence

Progress = Callable[[float], None]
ONE_BLAS_THREAD = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}  # workers' env: one
# BLAS thread each, so that N workers use N cores (small matrices gain nothing from BLAS threads)


class Cancelled(Exception):
    """The run is being cancelled (Ctrl-C): a job's report() raises it so the job stops."""


class Job(Protocol):
    def __call__(self, report: Progress) -> Any: ...


@dataclass(frozen=True)
class Outcome:
    """One finished job of `Executor.stream`: its index in the jobs, its result, or the error it raised
    (then result is None)."""

    index: int
    result: Any = None
    error: BaseException | None = None


class Executor(Protocol):
    workers: int

    def map(self, jobs: Sequence[Job], progress: Progress | None = None) -> list: ...

    def stream(self, jobs: Sequence[Job]) -> Iterator[Outcome]: ...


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

    def stream(self, jobs: Sequence[Job]) -> Iterator[Outcome]:
        for i, job in enumerate(jobs):
            try:
                yield Outcome(i, job(_quiet))
            except Exception as exc:  # noqa: BLE001  (a job's error is its outcome; Ctrl-C is not caught)
                yield Outcome(i, error=exc)


class Threads:
    """Jobs on up to `workers` threads of this process: for jobs that release the GIL."""

    def __init__(self, workers: int):
        self.workers = max(int(workers), 1)

    def map(self, jobs: Sequence[Job], progress: Progress | None = None) -> list:
        tracker = _Tracker(jobs, progress)
        with ThreadPoolExecutor(max_workers=min(self.workers, max(len(jobs), 1))) as pool:
            futures = [pool.submit(job, tracker.reporter(i)) for i, job in enumerate(jobs)]
            return _collect(futures, tracker)

    def stream(self, jobs: Sequence[Job]) -> Iterator[Outcome]:
        tracker = _Tracker(jobs, None)
        with ThreadPoolExecutor(max_workers=min(self.workers, max(len(jobs), 1))) as pool:
            futures = [pool.submit(job, tracker.reporter(i)) for i, job in enumerate(jobs)]
            yield from _stream(futures, tracker.cancelled.set)


class Processes:
    """Jobs on up to `workers` spawned worker processes: for jobs that hold the GIL.  Progress moves as
    jobs finish.  `env`: environment variables the workers start with (such as one BLAS thread each).
    `persistent`: keep the workers from one `map` to the next until `close()` (a caller that maps many
    small batches, such as a search's generations, then pays the interpreters' start-up and its
    per-process caches once); otherwise each `map` starts and ends its own."""

    def __init__(self, workers: int, env: dict[str, str] | None = None, persistent: bool = False):
        self.workers = max(int(workers), 1)
        self.env = dict(env or {})
        self.persistent = persistent
        self._pool = None

    def map(self, jobs: Sequence[Job], progress: Progress | None = None) -> list:
        tracker = _Tracker(jobs, progress)
        context = multiprocessing.get_context("spawn")
        if self.persistent:
            if self._pool is None:  # its workers ignore Ctrl-C and exit with their parent, as a study's do
                self._pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=context,
                                                 initializer=_worker_start)
            with _environment(self.env):  # the workers are spawned by the submits
                futures = [self._pool.submit(job, _quiet) for job in jobs]
            return _collect(futures, tracker)
        with ProcessPoolExecutor(max_workers=min(self.workers, max(len(jobs), 1)), mp_context=context) as pool:
            with _environment(self.env):
                futures = [pool.submit(job, _quiet) for job in jobs]
            return _collect(futures, tracker)

    def close(self) -> None:
        """End the persistent workers (nothing to do otherwise)."""
        if self._pool is not None:
            self._pool.shutdown(cancel_futures=True)
            self._pool = None

    def stream(self, jobs: Sequence[Job]) -> Iterator[Outcome]:
        """The workers ignore SIGINT (Ctrl-C reaches the whole process group): the parent stops the study,
        cancels what has not started and waits for the running jobs, so no worker prints a traceback; a
        worker whose parent is killed exits."""
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=min(self.workers, max(len(jobs), 1)), mp_context=context,
                                 initializer=_worker_start) as pool:
            with _environment(self.env):  # the workers are spawned by the submits
                futures = [pool.submit(job, _quiet) for job in jobs]
            yield from _stream(futures, lambda: None)


def _quiet(fraction: float) -> None:
    """A worker process's report(): progress shows when its job returns."""


@contextmanager
def _environment(env: dict[str, str]):
    """os.environ with `env` set for the block (what spawned processes inherit), then as it was."""
    saved = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _worker_start() -> None:
    """A study worker: ignore Ctrl-C (the parent stops the study) and exit when the parent is gone (a
    killed study leaves no orphan working on)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    parent = os.getppid()

    def watch():
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="parent-watch").start()


def _stream(futures, cancel: Callable[[], None]) -> Iterator[Outcome]:
    """Outcomes of the futures as they finish; on Ctrl-C (or the consumer closing the stream) the rest
    are cancelled, the running ones stop at their next report, and the interrupt is raised."""
    index = {f: i for i, f in enumerate(futures)}
    pending = set(futures)
    try:
        while pending:
            finished, pending = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
            for f in sorted(finished, key=index.get):
                error = f.exception()
                yield Outcome(index[f], None if error is not None else f.result(), error)
    except BaseException:
        cancel()
        for f in futures:
            f.cancel()
        wait(futures)
        raise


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


class Dask:
    """Jobs on a dask.distributed cluster (`address`: the scheduler's, tcp://HOST:PORT): each job is
    submitted as it is (pickled, like the process workers'), results come back as they finish.  `workers`
    is the cluster's thread count when connected.  Its workers must import this package (the same
    environment)."""

    def __init__(self, address: str, timeout_s: float = 30.0):
        try:
            from distributed import Client
        except ImportError as exc:  # the optional engine is not installed
            raise RuntimeError(f"--scheduler needs dask.distributed (pip install 'dask[distributed]'): {exc}") from None
        self.address = address
        self.client = Client(address, timeout=timeout_s, set_as_default=False)
        self.workers = max(sum(w.get("nthreads", 1) for w in self.client.scheduler_info()["workers"].values()), 1)

    def close(self) -> None:
        self.client.close()

    def map(self, jobs: Sequence[Job], progress: Progress | None = None) -> list:
        futures = self.client.map(_run_quiet, list(jobs), pure=False)
        results = []
        try:
            for i, f in enumerate(futures):
                results.append(f.result())
                if progress is not None:
                    progress((i + 1) / len(futures))
        except BaseException:
            self.client.cancel(futures)
            raise
        return results

    def stream(self, jobs: Sequence[Job]) -> Iterator[Outcome]:
        from distributed import as_completed

        futures = self.client.map(_run_quiet, list(jobs), pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        try:
            with self.client.as_current():
                finished = list(futures) and as_completed(futures)
            for f in finished:
                if f.status == "error":
                    yield Outcome(index[f.key], error=f.exception())
                else:
                    yield Outcome(index[f.key], f.result())
        except BaseException:
            self.client.cancel(futures)
            raise


def _run_quiet(job: Job):
    """A cluster worker runs a job without progress reports (progress shows as jobs finish)."""
    return job(_quiet)


def cluster_executor(address: str) -> Dask:
    """The Dask backend at a scheduler's address (tcp://HOST:PORT); dask is imported here, only when asked."""
    return Dask(address)
