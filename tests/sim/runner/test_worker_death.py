"""A dead N-body worker: one error line, an exact resume, and the grid's restart."""

import functools
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from dcaf_sim import grid
from dcaf_sim.grid import engine
from dcaf_sim.run import run_model, runfile

pytestmark = pytest.mark.amuse

HERE = Path(__file__).parent
sys.path.insert(0, str(HERE))
import worker_killer  # noqa: E402

RUN_TOML = """
[gas]
model = "parameterized"
M0 = 300.0
R_pl0 = 1.0
t_ge = 0.5
t_exp = 0.5
F_ret_max = 2.0

[stars]
start = "gradual"
n_stars = 60
imf = "kroupa"

[run]
integrator = "{integrator}"
t_end = 1.0
dt_output = 0.125
seed = 3
checkpoint_every = 3
"""


def _cli_with_a_killed_worker(config, out, after_output):
    """`dcaf-sim run CONFIG -o OUT` in a fresh interpreter whose worker dies after an output."""
    code = (
        "import sys; sys.path.insert(0, sys.argv[1]); import worker_killer; "
        "worker_killer.install(int(sys.argv[2])); from dcaf_sim.cli import main; "
        "sys.exit(main(['run', sys.argv[3], '-o', sys.argv[4], '--no-progress']))"
    )
    return subprocess.run(
        [sys.executable, "-c", code, str(HERE), str(after_output), str(config), str(out)],
        capture_output=True,
        text=True,
        timeout=300,
    )


def _identical(a, b, *, atol=0.0):
    """Same outputs: bit for bit (atol 0), or to ``atol`` (pc, km/s, relative energy)."""
    a, b = runfile.read_run(a), runfile.read_run(b)
    assert a.complete and b.complete
    np.testing.assert_array_equal(a.times, b.times)
    for i in range(a.n_outputs):
        np.testing.assert_array_equal(a.snapshot(i)["id"], b.snapshot(i)["id"])
        for key in ("position", "velocity"):
            np.testing.assert_allclose(a.snapshot(i)[key], b.snapshot(i)[key], rtol=0, atol=atol)
    np.testing.assert_allclose(a.energy["total_error"], b.energy["total_error"], rtol=0, atol=atol)


@pytest.mark.parametrize("integrator", ["ph4", pytest.param("petar", marks=pytest.mark.petar)])
def test_killed_worker_ends_the_run_with_one_line_and_it_resumes_exactly(tmp_path, integrator):
    config = tmp_path / "run.toml"
    config.write_text(RUN_TOML.format(integrator=integrator))
    reference = run_model(config, tmp_path / "reference.h5")
    out = tmp_path / "killed.h5"
    r = _cli_with_a_killed_worker(config, out, after_output=5)  # checkpoint at output 3
    assert r.returncode == 1
    (line,) = r.stderr.strip().splitlines()  # one line: no AMUSE tracebacks, no mpiexec boxes
    assert re.fullmatch(
        rf"dcaf-sim run: error: {re.escape(str(out))}: the {integrator} worker died at "
        r"t = 0\.625 Myr \(its process exited with status 137, signal 9\); its last "
        r"checkpoint is at t = 0\.375 Myr; run the same command again to resume from there",
        line,
    ), line
    assert runfile.read_checkpoint(out)["snapshot"] == 3 and not engine.is_complete(out)
    rerun = subprocess.run(
        [sys.executable, "-m", "dcaf_sim.cli", "run", str(config), "-o", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert rerun.returncode == 0, rerun.stderr
    assert "resuming" in rerun.stderr and "t = 0.375 Myr" in rerun.stderr
    # the resumed run is the uninterrupted one: ph4 bit for bit; PeTar's worker is not
    # bitwise reproducible run to run (docs/method.md section 2.3.1), so to 1e-9
    _identical(reference, out, atol=0.0 if integrator == "ph4" else 1e-9)


GRID_TOML = """
name = "kill"
realizations = 1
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
SFE = [0.15]
t_exp_over_tff = [0.1]
[config.run]
checkpoint_every = 2
"""


def test_grid_restarts_a_realization_whose_worker_died_from_its_checkpoint(tmp_path, caplog):
    from distributed import Client

    f = tmp_path / "kill.toml"
    f.write_text(GRID_TOML)
    g = grid.load_grid(f)
    (task,) = g.tasks()
    reference = run_model(task.config, tmp_path / "reference.h5")
    out = tmp_path / "out"
    with Client(processes=False, n_workers=1, threads_per_worker=1, dashboard_address=None) as c:
        rep = engine.run_grid(
            g,
            out,
            client=c,
            task_function=functools.partial(worker_killer.killing_task, after_output=5),
            progress=False,
        )
    assert rep.ok and rep.worker_restarts == {task.key: 1}
    path = out / task.output
    assert path.with_suffix(".killed").read_text() == "killed after output 5\n"
    restart = [r.getMessage() for r in caplog.records if "restarting it" in r.getMessage()]
    assert len(restart) == 1
    assert "its last checkpoint is at t = 1 Myr" in restart[0]  # outputs 0-4 were kept
    _identical(reference, path)
    from astropy.table import Table

    results = Table.read(out / engine.RESULTS_FILE)
    assert list(results["status"]) == ["complete"]
    assert results.meta["provenance"]["worker_restarts"] == {task.key: 1}
