"""Run and grid folders moved or copied as a whole resume; a mismatch says what differs."""

import json
import subprocess

import pytest

from dcaf_sim.config import load_config
from dcaf_sim.grid.engine import is_complete
from dcaf_sim.run import run_model
from dcaf_sim.run.runfile import read_run

from .conftest import cli, write_extraction

pytestmark = pytest.mark.amuse

STUDY_TOML = """
[gas]
law = "tabulated"
table = "extract/gas_table.ecsv"
t_ge = 1.0
[stars]
births = "extract"
[run]
t_end = 1.0
dt_output = 0.125
seed = 3
checkpoint_every = 2
"""


def _copy(src, dst):
    subprocess.run(["cp", "-a", str(src), str(dst)], check=True)


def test_a_copied_run_folder_resumes_from_its_checkpoint(tmp_path):
    study = tmp_path / "study"
    write_extraction(study / "extract")
    (study / "run.toml").write_text(STUDY_TOML)
    run = study / "runs" / "tab.h5"
    run_model(load_config(study / "run.toml"), run, stop_after_outputs=5)  # killed at 0.625
    data = read_run(run)
    assert not data.complete and data.n_outputs == 5  # checkpoint at output 4, t = 0.5 Myr
    assert data.config["gas"]["table"] == "../extract/gas_table.ecsv"
    assert data.config["stars"]["births"] == "../extract/births.ecsv"
    copy = tmp_path / "copy"
    _copy(study, copy)
    r = cli("dcaf-sim", "run", copy / "run.toml", "-o", copy / "runs" / "tab.h5", "--no-progress")
    assert r.returncode == 0, r.stderr
    assert "resuming" in r.stderr and "from t = 0.5 Myr" in r.stderr
    resumed = read_run(copy / "runs" / "tab.h5")
    assert resumed.complete and resumed.n_outputs == 9
    assert not read_run(run).complete  # the original folder is untouched


def test_copied_benchmark_run_is_found_complete_and_a_mismatch_names_keys(tmp_path):
    study = tmp_path / "study"
    write_extraction(study / "extract")
    args = ["--from-extract", study / "extract", "--gas", "tabulated", "--t-end", 0.25]
    args += ["--dt-output", 0.125, "--no-progress"]
    cli("dcaf-sim", "run", *args, "-o", study / "bench.h5", check=True)
    copy = tmp_path / "copy"
    _copy(study, copy)
    # the copy's tables rewritten with the same data (new provenance) are the same inputs
    write_extraction(copy / "extract")
    args[1] = copy / "extract"
    again = cli("dcaf-sim", "run", *args, "-o", copy / "bench.h5", check=True)
    assert "is complete; nothing to do" in again.stderr

    other = cli("dcaf-sim", "run", *args, "--seed", 9, "-o", copy / "bench.h5")
    assert other.returncode == 1 and len(other.stderr.strip().splitlines()) == 1
    assert "[run] seed is 0 in the file, 9 now" in other.stderr
    assert "Traceback" not in other.stderr

    write_extraction(copy / "extract", mass_scale=1.1)  # the data changed
    changed = cli("dcaf-sim", "run", *args, "-o", copy / "bench.h5")
    assert changed.returncode == 1
    assert '[gas] table ("extract/gas_table.ecsv"): its data changed' in changed.stderr


def test_demo_with_other_settings_is_one_line_not_a_traceback(tmp_path):
    truth = tmp_path / "demo" / "snapshots" / "dcaf_synthetic.json"
    truth.parent.mkdir(parents=True)
    truth.write_text(json.dumps({"seed": 1, "n_gas": 50_000, "times_myr": [0.0] * 24}))
    r = cli("dcaf-sim", "demo", "-o", tmp_path / "demo", "--seed", 3, "--no-progress")
    assert r.returncode == 1 and "Traceback" not in r.stderr
    (line,) = [x for x in r.stderr.splitlines() if "error" in x]
    assert line.startswith("dcaf-sim demo: error: ") and "seed 1 there, 3 now" in line


def test_a_copied_grid_folder_resumes_and_names_its_sources_relatively(tiny_grid, tmp_path):
    study, outdir, done = tiny_grid
    assert "2/2 complete (2 run now, 0 already done)" in done.stdout
    record = json.loads((outdir / "grid.json").read_text())
    assert record["source"] == "../grid.toml"
    sources = {m["name"]: m["source"] for m in record["models"]}
    assert sources["bench"] == "../extract" and "table2" in sources.values()
    copy = tmp_path / "copy"
    _copy(study, copy)
    r = cli("dcaf-sim", "grid", copy / "grid.toml", "-o", copy / "out", "--workers", 1)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "2/2 complete (0 run now, 2 already done)" in r.stdout
    assert all(is_complete(p) for p in (copy / "out" / "runs").rglob("*.h5"))
