"""executor: ordered results, job-naming errors, serial / process pool / Dask parity."""

from __future__ import annotations

import math
import os
import re

import pytest

from socialnav_lib.core.executor import (
    JobError,
    SerialExecutor,
    executor_for,
    job_line,
    make_executor,
    map_jobs,
    run_jobs,
    shared_pool,
)


def job_fn(job: dict) -> tuple[int, float]:
    """A toy job, importable by worker processes: (index, a deterministic float)."""
    if job.get("fail"):
        raise ValueError(f"bad job {job['i']}")
    return job["i"], math.sin(job["i"]) * job["scale"]


def worker_pid(_: int) -> int:
    return os.getpid()


JOBS = [{"i": i, "scale": 0.5 + i} for i in range(6)]
EXPECTED = [job_fn(j) for j in JOBS]


def test_serial_runs_in_process_in_order():
    ex = make_executor(workers=1)
    assert isinstance(ex, SerialExecutor) and isinstance(make_executor(0), SerialExecutor)
    assert map_jobs(ex, job_fn, JOBS, "serial", progress=False) == EXPECTED
    assert map_jobs(ex, worker_pid, [0, 1], "pid", progress=False) == [os.getpid()] * 2
    with pytest.raises(
        JobError, match=r"serial: job 2 \(\{'i': 2, .*\) failed: ValueError: bad job 2"
    ):
        map_jobs(ex, job_fn, [*JOBS[:2], {"i": 2, "fail": True}], "serial", progress=False)
    with pytest.raises(ValueError, match="workers must be >= 0"):
        make_executor(-1)


def test_a_shared_pool_serves_every_call_within_it_and_only_its_own_arguments():
    def pids(workers: int) -> set[int]:
        with executor_for(workers) as ex:
            return set(map_jobs(ex, worker_pid, range(8), "pid", progress=False))

    with shared_pool(2) as pool:
        first, second = pids(2), pids(2)
        with shared_pool(2) as inner:  # nested: the outer pool
            assert inner is pool and pids(2) <= first | second
        assert first | second <= set(pool._processes) and len(first | second) <= 2
        assert pids(1) == {os.getpid()}  # other arguments: their own executor
        assert pids(3).isdisjoint(first | second)
    assert pids(2).isdisjoint(first | second)  # after it: a new pool per call
    with shared_pool(2) as pool:
        pass
    with pytest.raises(RuntimeError, match="shutdown"):
        pool.submit(worker_pid, 0)  # shut down on exit


def test_process_pool_results_in_job_order_and_errors_name_the_job():
    jobs = [*JOBS, {"i": 6, "fail": True}]
    with make_executor(workers=2) as ex:
        assert map_jobs(ex, job_fn, JOBS, "pool", progress=False) == EXPECTED
        assert os.getpid() not in map_jobs(ex, worker_pid, [0, 1], "pid", progress=False)
        with pytest.raises(JobError) as info:
            map_jobs(ex, job_fn, jobs, "pool", progress=False)
    assert info.value.index == 6 and info.value.job == jobs[6]
    assert "pool: job 6" in str(info.value) and "bad job 6" in str(info.value)
    assert isinstance(info.value.__cause__, ValueError)


def test_dask_local_cluster_gives_the_same_results():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        with make_executor(address=cluster.scheduler_address) as ex:
            assert map_jobs(ex, job_fn, JOBS, "dask", progress=False) == EXPECTED
            with pytest.raises(JobError, match=r"dask: job 1 .* bad job 1"):
                map_jobs(ex, job_fn, [JOBS[0], {"i": 1, "fail": True}], "dask", progress=False)


def test_missing_dask_gives_install_hint(monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_distributed(name, *args, **kwargs):
        if name.startswith("distributed"):
            raise ImportError(f"No module named {name!r}")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_distributed)
    with pytest.raises(ImportError, match=r"pip install 'socialnav_lib\[dask\]'"):
        make_executor(address="tcp://127.0.0.1:1")


class _Job:
    """A job for run_jobs: cached or not, with a cost; running it appends its name to a log."""

    def __init__(self, name, cached, cost=None):
        self.name, self._cached = name, cached
        if cost is not None:
            self.cost = cost

    def cached(self):
        return self._cached


def test_run_jobs_reads_cached_jobs_first_and_runs_the_costliest_first():
    log = []

    def fn(job):
        log.append(job.name)
        return job.name.upper()

    jobs = [_Job("a", False, 1), _Job("b", True, 5), _Job("c", False), _Job("d", False, 3)]
    assert run_jobs(jobs, fn, workers=0, progress=False) == ["A", "B", "C", "D"]  # job order
    assert log == ["b", "d", "a", "c"]  # cached in-process, then by cost (none: 0)
    with pytest.raises(JobError, match="jobs: job 0"):
        run_jobs([_Job("x", False)], lambda job: 1 / 0, workers=0, progress=False)


def test_every_finished_job_prints_its_method_run_hold_seconds_and_the_jobs_left(capsys):
    from dataclasses import dataclass

    @dataclass(frozen=True)
    class Job:
        method: str
        run: int
        hold: float

    jobs = [Job("BC", 0, 0.0), Job("GE+CNMP", 1, 1.5)]
    assert map_jobs(SerialExecutor(), lambda j: j.run, jobs, "train policies") == [0, 1]
    out = capsys.readouterr()
    lines = [x for x in (out.out + out.err).splitlines() if "done in" in x]
    assert re.fullmatch(
        r"train policies: BC, run 0, hold 0 s done in \d+\.\d s; 1 job\(s\) left", lines[0]
    )
    assert lines[1].startswith("train policies: GE+CNMP, run 1, hold 1.5 s done in ")
    assert lines[1].endswith("; 0 job(s) left")
    assert job_line("x", 3, {"i": 3}, 2.04, 5) == "x: job 3 done in 2.0 s; 5 job(s) left"
    map_jobs(SerialExecutor(), lambda j: j.run, jobs, "quiet", progress=False)
    assert "done in" not in "".join(capsys.readouterr())  # progress=False: no lines
