"""The engine through dask-jobqueue's SLURMCluster on a real one-node SLURM (docs/grid.md)."""

import subprocess
import sys
from pathlib import Path

import pytest
from astropy.table import Table

from dcaf_sim.grid import engine

sys.path.insert(0, str(Path(__file__).parent))
from grid_driver import synthetic_grid
from slurm_cluster import OneNodeSlurm, unavailable_reason

pytestmark = pytest.mark.slurm


@pytest.fixture(scope="module")
def slurm():
    reason = unavailable_reason()
    if reason:
        pytest.skip(f"no one-node SLURM here: {reason}")
    cluster = OneNodeSlurm()
    try:
        cluster.start()
    except (RuntimeError, OSError, subprocess.SubprocessError) as exc:
        cluster.stop()
        pytest.skip(f"one-node SLURM did not start: {exc}")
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


@pytest.mark.amuse
def test_real_realizations_as_slurm_jobs(slurm, tmp_path):
    """Two tiny ph4 realizations through SLURMCluster (sockets channel inside the jobs)."""
    from dcaf_sim import grid

    g = grid.grid_from_dict(
        {
            "name": "slurm-tiny",
            "realizations": 1,
            "defaults": {
                "M_star": 40.0,
                "t_ge_over_tff": 1.0,
                "eta_sigma": 0.3,
                "eta_r": 0.5,
                "kappa_sigma": 1.8,
                "F_ret_max": 2.5,
                "t_ff": 0.5,
                "t_end": 1.5,
                "t_exp_over_tff": 0.5,
            },
            "product": {"SFE": [0.15, 0.5]},
        }
    )
    client, close = engine.start_cluster(
        cluster="slurm",
        queue=slurm.partition,
        cores=1,
        memory="2GB",
        jobs=2,
        local_directory=tmp_path,
        log_directory=tmp_path / "logs",
    )
    try:
        rep = engine.run_grid(g, tmp_path / "out", client=client, progress=False)
    finally:
        close()
    assert rep.ok, rep.failed
    assert len(rep.computed) == 2
    for t in g.tasks():
        assert engine.is_complete(tmp_path / "out" / t.output)
        assert 0.0 <= rep.results[t.key]["bound_fraction"] <= 1.0
        assert rep.results[t.key]["energy_error_max"] < 1e-2
