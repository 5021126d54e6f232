"""The Dask engine on a cheap synthetic task: tables, resume after a kill, retries."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from astropy.table import Table

from dcaf_sim.grid import engine

sys.path.insert(0, str(Path(__file__).parent))
from grid_driver import synthetic_grid

DRIVER = Path(__file__).parent / "grid_driver.py"


@pytest.fixture(scope="module")
def client():
    c, close = engine.start_cluster(workers=2)
    yield c
    close()


def _lines(log):
    return Path(log).read_text().split() if Path(log).exists() else []


def test_grid_runs_writes_tables_and_skips_complete(tmp_path, client):
    log = tmp_path / "log"
    g = synthetic_grid(log, 0.02, realizations=2)
    rep = engine.run_grid(
        g,
        tmp_path / "out",
        client=client,
        task_function=engine.synthetic_task,
        analyze=engine.synthetic_analyze,
        progress=False,
    )
    assert rep.ok and len(rep.computed) == 8 and not rep.skipped
    res = Table.read(tmp_path / "out" / "grid_results.ecsv")
    assert len(res) == 8 and set(res["status"]) == {"complete"}
    assert res.meta["provenance"]["n_complete"] == 8
    assert list(res["seed"]) == [t.seed for t in g.tasks()]
    summ = Table.read(tmp_path / "out" / "grid_summary.ecsv")
    assert len(summ) == 4
    first = res[res["model"] == summ["model"][0]]
    assert summ["value_mean"][0] == pytest.approx(np.mean(first["value"]), rel=1e-12)
    assert summ["value_std"][0] == pytest.approx(np.std(first["value"], ddof=1), rel=1e-12)
    # second call: nothing recomputed, same results
    rep2 = engine.run_grid(
        g,
        tmp_path / "out",
        client=client,
        task_function=engine.synthetic_task,
        analyze=engine.synthetic_analyze,
        progress=False,
    )
    assert rep2.ok and not rep2.computed and len(rep2.skipped) == 8
    assert _lines(log).count("start") == 8
    # the cached measurements belong to their analyse function: another one recomputes
    path = tmp_path / "out" / g.tasks()[0].output
    again = engine.analyze_cached(path, engine.synthetic_analyze)
    assert again["value"] == pytest.approx(res["value"][0])
    other = engine.analyze_cached(path, _other_analyze)
    assert other["value"] == -1.0 and "seed_mod" not in other


def _other_analyze(path):
    return {"value": -1.0}


def test_failing_task_is_retried_then_reported(tmp_path, client):
    log = tmp_path / "log"
    g = synthetic_grid(log, 0.0, realizations=1, fail_attempts=2)
    rep = engine.run_grid(
        g,
        tmp_path / "a",
        client=client,
        task_function=engine.synthetic_task,
        analyze=engine.synthetic_analyze,
        retries=2,
        progress=False,
    )
    assert rep.ok and len(rep.computed) == 4  # third attempt succeeds
    rep = engine.run_grid(
        g,
        tmp_path / "b",
        client=client,
        task_function=engine.synthetic_task,
        analyze=engine.synthetic_analyze,
        retries=1,
        progress=False,
    )
    assert not rep.ok and len(rep.failed) == 4
    assert all("synthetic failure 2 of 2" in m for m in rep.failed.values())
    res = Table.read(tmp_path / "b" / "grid_results.ecsv")
    assert set(res["status"]) == {"failed"}
    assert res.meta["provenance"]["n_failed"] == 4


def test_killed_grid_resumes_without_recomputing(tmp_path, client):
    out, log = tmp_path / "out", tmp_path / "log"
    proc = subprocess.Popen(
        [sys.executable, str(DRIVER), str(out), str(log), "0.4"],
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and _lines(log).count("done") < 4:
            time.sleep(0.05)
        assert _lines(log).count("done") >= 4, "driver made no progress"
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the engine and its worker processes
        proc.wait(timeout=30)
    text = log.read_text().splitlines()
    g = synthetic_grid(log, 0.05)
    done_before = {line.split()[1] for line in text if line.startswith("done")}
    complete_before = {t.key for t in g.tasks() if engine.is_complete(out / t.output)}
    assert done_before <= complete_before
    assert 4 <= len(complete_before) < 12, "kill came too late to test resuming"
    n_before = len(text)
    rep = engine.run_grid(
        g,
        out,
        client=client,
        task_function=engine.synthetic_task,
        analyze=engine.synthetic_analyze,
        progress=False,
    )
    assert rep.ok and len(rep.results) == 12
    assert set(rep.skipped) == complete_before
    started_after = [
        line.split()[1]
        for line in log.read_text().splitlines()[n_before:]
        if line.startswith("start")
    ]
    assert not complete_before & set(started_after), "a complete realization was recomputed"
    assert sorted(started_after) == sorted({t.key for t in g.tasks()} - complete_before)
    assert all(engine.is_complete(out / t.output) for t in g.tasks())
    assert not list(out.rglob(".*.tmp")), "partial files left behind"


@pytest.mark.parametrize("kind", ["slurm", "pbs"])
def test_batch_jobs_log_where_told(kind, tmp_path, capsys):
    from dcaf_sim import cli

    logs = tmp_path / "job-logs"
    script = engine.job_script(kind, log_directory=logs)
    flag = "#SBATCH -e" if kind == "slurm" else "#PBS -e"
    assert f"{flag} {logs}/" in script
    # the same option on both command lines, seen in a dry run's job script
    args = ["grid", "--preset", "paper-demo", "--dry-run", "--json",
            "--cluster", kind, "--log-directory", str(logs)]  # fmt: skip
    assert cli.main(args) == 0
    assert f"{flag} {logs}/" in json.loads(capsys.readouterr().out)["job_script"]


@pytest.mark.parametrize("kind", ["slurm", "pbs"])
def test_batch_job_script_exports_openmpi_root_and_uses_this_python(kind):
    script = engine.job_script(kind, queue="q1", cores=2, memory="4GB", walltime="01:00:00")
    assert "export OMPI_ALLOW_RUN_AS_ROOT=1" in script
    assert "export OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1" in script
    assert "export DCAF_AMUSE_CHANNEL=sockets" in script
    assert sys.executable in script
    assert "--nthreads 1" in script and "--nworkers 2" in script
    assert "q1" in script and "01:00:00" in script
    with pytest.raises(ValueError, match="cluster"):
        engine.job_script("lsf")


def test_grid_on_a_running_scheduler_by_address(tmp_path, client):
    addr = client.scheduler.address
    other, close = engine.start_cluster(scheduler=addr)
    try:
        g = synthetic_grid(tmp_path / "log", 0.0, realizations=1)
        rep = engine.run_grid(
            g,
            tmp_path / "out",
            client=other,
            task_function=engine.synthetic_task,
            analyze=engine.synthetic_analyze,
            progress=False,
        )
    finally:
        close()
    assert rep.ok and len(rep.computed) == 4


def test_two_engines_cannot_share_an_outdir(tmp_path):
    g = synthetic_grid(tmp_path / "log", 0.0, realizations=1)
    with engine._outdir_lock(tmp_path), pytest.raises(OSError, match="in use by another"):
        engine.run_grid(g, tmp_path, client=None, task_function=engine.synthetic_task)
    assert not (tmp_path / "runs").exists()
