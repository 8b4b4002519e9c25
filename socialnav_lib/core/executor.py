"""Independent jobs (runs x methods, the 45 ablation trainings) through one Executor interface.

:func:`make_executor` gives a :class:`concurrent.futures.Executor`: in-process and serial for
``workers`` 0 or 1 (for debugging), a local process pool (``spawn`` context, so torch and its
thread pools are safe in workers) by default, or a Dask distributed executor when a scheduler
address is given (``pip install 'socialnav_lib[dask]'``). :func:`map_jobs` runs a list of jobs on
any of them with a progress bar and one line per finished job (:func:`job_line`), and returns the
results in job order. Within :func:`shared_pool`, every call for the same workers and address
uses one executor (a process pool's start costs seconds, and a stage may run a dozen calls).

Jobs and the job function must be picklable: a module-level function and plain data. Dask
workers must be able to import the function's module (e.g. ``socialnav_lib`` installed there).
"""

from __future__ import annotations

import multiprocessing
import os
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Executor, Future, ProcessPoolExecutor, as_completed
from contextlib import contextmanager, nullcontext
from dataclasses import dataclass
from typing import Any

from tqdm import tqdm

_DASK_HINT = "pip install 'socialnav_lib[dask]'"
_THREAD_VARS = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")


class JobError(RuntimeError):
    """A job raised in a worker. ``index`` and ``job`` name it; the worker's exception is the
    ``__cause__``."""

    def __init__(self, desc: str, index: int, job: Any, exc: BaseException):
        self.index, self.job = index, job
        super().__init__(f"{desc}: job {index} ({job!r:.200}) failed: {type(exc).__name__}: {exc}")


class SerialExecutor(Executor):
    """Runs each submitted call at once, in this process (``workers`` 0 or 1): exceptions and
    breakpoints behave as in a plain loop."""

    def submit(self, fn: Callable, /, *args: Any, **kwargs: Any) -> Future:
        future: Future = Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except Exception as exc:
            future.set_exception(exc)
        return future


def _limit_threads(n: int) -> None:
    """Worker initialiser: at most ``n`` BLAS/OpenMP/torch threads, so workers do not
    oversubscribe the cores (torch reads OMP_NUM_THREADS when it is imported)."""
    for var in _THREAD_VARS:
        os.environ[var] = str(n)
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(n)


@contextmanager
def one_torch_thread() -> Iterator[None]:
    """Torch on one thread while inside, the number before restored on exit: what every job
    runs on (jobs run in parallel processes, one core each) and what the main process's small
    model calls want (several times slower on two threads of a shared machine)."""
    import torch  # here: the executor itself must not import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(threads)


def _dask_executor(address: str) -> Executor:
    """A ``distributed`` executor on the scheduler at ``address``; shutting it down closes the
    client. Calls are submitted with ``pure=False`` (each job runs, even when two are equal)."""
    try:
        from distributed import Client
        from distributed.cfexecutor import ClientExecutor
    except ImportError as exc:
        raise ImportError(
            f"a Dask scheduler address ({address}) was given but dask.distributed is not "
            f"installed: {_DASK_HINT}"
        ) from exc

    class DaskExecutor(ClientExecutor):
        """ClientExecutor that owns (and closes) its Client."""

        def shutdown(self, wait: bool = True, **_: Any) -> None:
            super().shutdown(wait=wait)
            self._client.close()

    return DaskExecutor(Client(address), pure=False)


def make_executor(
    workers: int = 2, address: str | None = None, *, threads_per_worker: int | None = None
) -> Executor:
    """An Executor for independent jobs; use it as a context manager.

    ``address`` (e.g. ``"tcp://10.0.0.5:8786"``) selects a Dask cluster (``workers`` is then
    ignored: the cluster has its own). Otherwise ``workers`` <= 1 runs serially in-process and
    ``workers`` >= 2 starts that many spawned processes, each limited to
    ``threads_per_worker`` threads (default: CPU count // workers, at least 1).
    """
    if address is not None:
        return _dask_executor(address)
    if workers < 0:
        raise ValueError(f"workers must be >= 0, got {workers}")
    if workers <= 1:
        return SerialExecutor()
    threads = threads_per_worker or max(1, (os.cpu_count() or 1) // workers)
    return ProcessPoolExecutor(
        max_workers=workers,
        mp_context=multiprocessing.get_context("spawn"),
        initializer=_limit_threads,
        initargs=(threads,),
    )


_SHARED: dict[tuple[int, str | None], Executor] = {}
"""The executors of the active :func:`shared_pool` calls, by (workers, address)."""


@contextmanager
def shared_pool(workers: int = 2, address: str | None = None) -> Iterator[Executor]:
    """Within it, :func:`executor_for` (so every :func:`run_jobs`) with ``workers`` and
    ``address`` gives one executor (:func:`make_executor`), started once and shut down on exit,
    instead of one per call. A job must not rely on a fresh worker: every job seeds what it
    draws. Nested calls for the same arguments reuse the outer executor."""
    key = (workers, address)
    if key in _SHARED:
        yield _SHARED[key]
        return
    with make_executor(workers, address) as executor:
        _SHARED[key] = executor
        try:
            yield executor
        finally:
            del _SHARED[key]


def executor_for(workers: int = 2, address: str | None = None):
    """A context manager giving an executor for ``workers`` and ``address``: the active
    :func:`shared_pool`'s (left running on exit), else a new :func:`make_executor` (shut down
    on exit)."""
    shared = _SHARED.get((workers, address))
    return nullcontext(shared) if shared is not None else make_executor(workers, address)


JOB_FIELDS = (("dataset", "{}"), ("method", "{}"), ("run", "run {}"), ("hold", "hold {:g} s"))
"""The job attributes a finished job's line names, where the job has them, and their format."""


def job_line(desc: str, index: int, job: Any, seconds: float, left: int) -> str:
    """The line printed when a job has finished: ``desc``, the job's method, run and hold (the
    attributes of :data:`JOB_FIELDS` it has; else its index), its seconds, the jobs left."""
    named = [fmt.format(getattr(job, k)) for k, fmt in JOB_FIELDS if hasattr(job, k)]
    what = ", ".join(named) or f"job {index}"
    return f"{desc}: {what} done in {seconds:.1f} s; {left} job(s) left"


@dataclass(frozen=True)
class _Timed:
    """``fn`` returning ``(fn(job), seconds it took)``, timed where it runs (a worker's queue
    time is not counted); picklable when ``fn`` is."""

    fn: Callable[[Any], Any]

    def __call__(self, job: Any) -> tuple[Any, float]:
        start = time.perf_counter()
        return self.fn(job), time.perf_counter() - start


def map_jobs(
    executor: Executor, fn: Callable[[Any], Any], jobs: Sequence[Any], desc: str, progress=True
) -> list:
    """``[fn(job) for job in jobs]`` computed on ``executor``, in job order.

    All jobs are submitted at once; a tqdm bar (``desc``) advances as they complete, and with
    ``progress`` each finished job prints its :func:`job_line`. The first job to fail cancels the
    jobs not yet started and raises :class:`JobError` naming it.
    """
    jobs = list(jobs)
    results: list = [None] * len(jobs)
    timed = _Timed(fn)
    with tqdm(total=len(jobs), desc=desc, disable=not progress) as bar:

        def finished(i: int, outcome: tuple[Any, float]) -> None:
            results[i], seconds = outcome
            bar.update()
            if progress:
                bar.write(job_line(desc, i, jobs[i], seconds, bar.total - bar.n))

        if isinstance(executor, SerialExecutor):  # run lazily, so the bar moves
            for i, job in enumerate(jobs):
                try:
                    outcome = timed(job)
                except Exception as exc:
                    raise JobError(desc, i, job, exc) from exc
                finished(i, outcome)
            return results
        futures = {executor.submit(timed, job): i for i, job in enumerate(jobs)}
        try:
            for future in as_completed(futures):
                i = futures[future]
                try:
                    outcome = future.result()
                except Exception as exc:
                    raise JobError(desc, i, jobs[i], exc) from exc
                finished(i, outcome)
        except BaseException:
            for future in futures:
                future.cancel()
            raise
    return results


def run_jobs(
    jobs: Sequence[Any],
    fn: Callable[[Any], Any],
    workers: int = 2,
    address: str | None = None,
    desc: str = "jobs",
    progress: bool = True,
) -> list:
    """``[fn(job) for job in jobs]``, in job order: the one runner of every stage's cached jobs.

    A job whose artefacts are all cached (``job.cached()``) is read here, in this process; the
    others go through :func:`executor_for` (``workers``, ``address``), the costliest first
    (``job.cost``, 0 for a job without one), so that the long ones do not end up last on one
    worker. ``fn`` installs each job's artefacts as soon as the job is done, so an interrupted
    call resumes; the first failure raises :class:`JobError` naming the job. ``fn`` must be
    picklable (a module-level function, or a ``functools.partial`` of one) for process pools.
    """
    results: list = [None] * len(jobs)
    pending = []
    for i, job in enumerate(jobs):
        if job.cached():
            results[i] = fn(job)
        else:
            pending.append(i)
    pending.sort(key=lambda i: -getattr(jobs[i], "cost", 0))
    if progress and jobs:
        print(
            f"{desc}: {len(jobs) - len(pending)} of {len(jobs)} job(s) cached, {len(pending)} to run"
        )
    if pending:
        with executor_for(workers, address) as executor:
            done = map_jobs(executor, fn, [jobs[i] for i in pending], desc, progress)
        for i, result in zip(pending, done, strict=True):
            results[i] = result
    return results
