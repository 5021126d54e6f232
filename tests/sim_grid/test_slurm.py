"""The engine through dask-jobqueue's SLURMCluster on a real one-node SLURM (FACTS.md)."""

import sys
from pathlib import Path

import pytest
from astropy.table import Table

from dcaf_sim import engine

sys.path.insert(0, str(Path(__file__).parent))
from grid_driver import synthetic_grid
from slurm_cluster import OneNodeSlurm, unavailable_reason

pytestmark = pytest.mark.slurm


@pytest.fixture(scope="module")
def slurm():
    reason = unavailable_reason()
    if reason:
        pytest.skip(f"no one-node SLURM here: {reason}")
    cluster = OneNodeSlurm().start()
    yield cluster
    cluster.stop()


def test_grid_tasks_run_as_slurm_jobs(slurm, tmp_path):
    g = synthetic_grid(tmp_path / "log", 0.05, realizations=1)
    client, close = engine.start_cluster(
        cluster="slurm",
        queue=slurm.partition,
        cores=1,
        memory="1GB",
        jobs=2,
        local_directory=tmp_path,
        log_directory=tmp_path / "logs",
    )
    try:
        rep = engine.run_grid(
            g,
            tmp_path / "out",
            client=client,
            task_function=engine.synthetic_task,
            analyze=engine.synthetic_analyze,
            progress=False,
        )
    finally:
        close()
    assert rep.ok and len(rep.computed) == 4
    jobs = {m["slurm_job_id"] for m in rep.results.values()}
    assert all(j > 0 for j in jobs), f"tasks did not run inside SLURM jobs: {jobs}"
    res = Table.read(tmp_path / "out" / "grid_results.ecsv")
    assert set(res["status"]) == {"complete"}
    assert list((tmp_path / "logs").glob("*.err")) or list((tmp_path / "logs").glob("*"))
