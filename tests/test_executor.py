"""executor: ordered results, job-naming errors, serial / process pool / Dask parity."""

from __future__ import annotations

import math
import os

import pytest

from socialnav_lib.executor import JobError, SerialExecutor, make_executor, map_jobs, run_jobs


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
