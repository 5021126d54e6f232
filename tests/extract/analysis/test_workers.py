"""The extraction's worker pool: results in call order, errors that name their file."""

import os

import pytest

from dcaf_extract.pipeline.workers import WorkerPool, start_method, start_pass
from dcaf_extract.snapshot import SnapshotValueError


def _where(i, scale):
    return i * scale, os.getpid()


def _fails_at(i, bad):
    if i == bad:
        raise SnapshotValueError(f"snap_{i:03d}.hdf5", "PartType0/Masses", "2 entries are NaN")
    return i


def test_pool_runs_in_workers_and_keeps_order():
    pool = WorkerPool(2)
    try:
        assert pool.method == start_method()
        got = start_pass(_where, [(i, 3) for i in range(12)], pool=pool).results()
    finally:
        pool.shutdown()
    assert [v for v, _ in got] == [3 * i for i in range(12)]
    pids = {pid for _, pid in got}
    assert os.getpid() not in pids and 1 <= len(pids) <= 2


def test_task_error_reaches_the_caller_whole():
    pool = WorkerPool(2)
    try:
        jobs = start_pass(_fails_at, [(i, 5) for i in range(8)], pool=pool)
        with pytest.raises(SnapshotValueError) as err:
            jobs.results()
    finally:
        pool.shutdown()
    assert str(err.value) == "snap_005.hdf5: PartType0/Masses: 2 entries are NaN"
    assert err.value.dataset == "PartType0/Masses"


def test_without_pool_tasks_run_here_when_asked():
    calls = []

    def record(i):
        calls.append(i)
        return os.getpid()

    jobs = start_pass(record, [(i,) for i in range(4)])
    assert calls == []  # nothing runs before the results are asked for
    assert jobs.results() == [os.getpid()] * 4
    assert calls == [0, 1, 2, 3]


@pytest.mark.parametrize("method", ["fork", "spawn"])
def test_workers_and_the_run_use_one_blas_thread(method):
    from threadpoolctl import threadpool_limits

    from dcaf_extract.pipeline.workers import single_thread_blas

    def _blas_threads():  # local: cloudpickle sends it by value, also to a spawned worker
        import numpy  # noqa: F401  (loads the BLAS, in a spawned worker too)
        from threadpoolctl import threadpool_info

        libs = threadpool_info()
        return sorted({lib["num_threads"] for lib in libs if lib["user_api"] == "blas"})

    # raise this process's BLAS to two threads first, so that a worker that merely
    # inherited or defaulted to it would report 2
    with threadpool_limits(limits=2, user_api="blas"):
        if _blas_threads() != [2]:
            pytest.skip("this BLAS cannot run two threads here")
        pool = WorkerPool(2, method=method)
        try:
            got = start_pass(_blas_threads, [()] * 4, pool=pool).results()
        finally:
            pool.shutdown()
        assert got == [[1]] * 4
        with single_thread_blas():
            assert _blas_threads() == [1]
        assert _blas_threads() == [2]  # restored on leaving
