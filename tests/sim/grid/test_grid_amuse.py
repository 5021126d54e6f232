"""`dcaf-sim grid` end to end with real ph4 runs (the CI smoke test), and a real kill-resume."""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from astropy.table import Table

from dcaf_sim import grid
from dcaf_sim.grid import engine

pytestmark = pytest.mark.amuse

TINY = """
name = "tiny"
realizations = {realizations}
[defaults]
M_star = 40.0
t_ge_over_tff = 1.0
eta_sigma = 0.3
eta_r = 0.5
kappa_sigma = 1.8
F_ret_max = 2.5
t_ff = 0.5
t_end = 2.0
[product]
SFE = [0.15, 0.5]
t_exp_over_tff = [0.1]
"""


def _grid_file(tmp_path, realizations):
    f = tmp_path / "tiny.toml"
    f.write_text(TINY.format(realizations=realizations))
    return f


def _cli(*args):
    return [sys.executable, "-m", "dcaf_sim.cli", "grid", *map(str, args)]


def test_grid_cli_runs_real_realizations(tmp_path):
    f = _grid_file(tmp_path, 1)
    out = tmp_path / "out"
    r = subprocess.run(
        _cli(f, "-o", out, "--workers", "2", "--no-progress"),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    assert "2/2 complete" in r.stdout
    res = Table.read(out / "grid_results.ecsv")
    assert list(res["status"]) == ["complete", "complete"]
    for key in ("drdt_kms", "sigma_max_3d_kms", "bound_fraction", "lsf", "t_exp_over_tcross"):
        assert np.all(np.isfinite(res[key])), key
    assert np.all((res["bound_fraction"] >= 0) & (res["bound_fraction"] <= 1))
    assert np.all(res["energy_error_max"] < 1e-2)
    g = grid.load_grid(f)
    assert list(res["seed"]) == [t.seed for t in g.tasks()]
    assert all(engine.is_complete(out / t.output) for t in g.tasks())
    summ = Table.read(out / "grid_summary.ecsv")
    assert len(summ) == 2 and list(summ["n_complete"]) == [1, 1]


def test_killed_real_grid_resumes(tmp_path):
    f = _grid_file(tmp_path, 3)
    out = tmp_path / "out"
    g = grid.load_grid(f)
    paths = [out / t.output for t in g.tasks()]
    proc = subprocess.Popen(
        _cli(f, "-o", out, "--workers", "2", "--no-progress"),
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline and sum(map(engine.is_complete, paths)) < 2:
            time.sleep(0.2)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the engine, its Dask workers, their ph4 workers
        proc.wait(timeout=30)
    done = {p: p.stat().st_mtime_ns for p in paths if engine.is_complete(p)}
    assert 2 <= len(done) < len(paths), "kill came too early or too late"
    r = subprocess.run(
        _cli(f, "-o", out, "--workers", "2", "--no-progress"),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    assert f"{len(paths) - len(done)} run now, {len(done)} already done" in r.stdout
    assert all(engine.is_complete(p) for p in paths)
    assert all(p.stat().st_mtime_ns == m for p, m in done.items()), "a finished run was redone"
    assert len(Table.read(out / "grid_results.ecsv")) == len(paths)


@pytest.mark.slow
def test_paper_demo_preset_gives_the_papers_numbers(tmp_path):
    """The reduced preset as it is (8 models x 2 realizations) against the paper's ranges.

    docs/method.md section 3 lists them; docs/benchmarks.md ("The paper's numbers from
    the reduced grid") has the measured values and why n_max/n_* is asserted more
    loosely than the paper's 5-30 model by model: with M_* = 200 Msun a few massive
    Kroupa stars set the mass-weighted R_h, so n(<R_h) scatters by a factor 2-4
    between realizations of one model.
    """
    out = tmp_path / "demo"
    r = subprocess.run(
        _cli("--preset", "paper-demo", "-o", out, "--workers", "2", "--no-progress"),
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    t = Table.read(out / "grid_summary.ecsv")
    assert len(t) == 8 and set(t["n_complete"]) == {2}
    row = {(m["SFE"], m["F_ret_max"], round(m["t_exp"] / m["t_ff"], 6)): m for m in t}
    # n_max / n_*: the paper's 5-30 across the grid; every model inside 2-40
    n_ratio = np.asarray(t["n_max_over_n_star_mean"])
    assert 5.0 <= np.median(n_ratio) <= 30.0
    assert np.all((n_ratio >= 2.0) & (n_ratio <= 40.0)), n_ratio
    # sigma_max / sigma_* with the 3-D sigma_max: the paper's ~1.5-4, inside 1.2-5
    s_ratio = np.asarray(t["sigma_max_over_sigma_star_mean"])
    assert np.all((s_ratio >= 1.2) & (s_ratio <= 5.0)), s_ratio
    # the impulsive corner: dR_h/dt / sigma_max of about 0.7 (between 0.5 and 1.0)
    for f_ret in (1.5, 4.0):
        impulsive = row[(0.15, f_ret, 0.1)]["drdt_over_sigma_max_mean"]
        assert 0.5 <= impulsive <= 1.0, (f_ret, impulsive)
    for f_ret in (1.5, 4.0):
        for x in (0.1, 1.0):
            low, high = row[(0.15, f_ret, x)], row[(0.5, f_ret, x)]
            # bound fraction rises with SFE; expansion is faster at low SFE
            assert high["bound_fraction_mean"] > low["bound_fraction_mean"]
            assert low["drdt_kms_mean"] > high["drdt_kms_mean"]
        for sfe in (0.15, 0.5):
            # slower expulsion keeps more bound
            assert (
                row[(sfe, f_ret, 1.0)]["bound_fraction_mean"]
                > row[(sfe, f_ret, 0.1)]["bound_fraction_mean"]
            )
    assert np.all(t["energy_error_max_mean"] < 1e-2)
