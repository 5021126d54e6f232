"""A grid file's relative paths are relative to the grid file, whatever the current directory."""

import json
from pathlib import Path

import numpy as np

from dcaf_extract import tables
from dcaf_extract.tables.schema import INTERVAL_PARAMETERS
from dcaf_sim.config import RunConfig
from dcaf_sim.config.paths import relative_sources
from dcaf_sim.grid import load_grid
from dcaf_sim.run.resume import check_resumable

from .conftest import cli, write_extraction

GRID_TOML = """
name = "paths"
realizations = 2
[defaults]
M_star = 40.0
t_ge_over_tff = 1.0
eta_sigma = 0.3
eta_r = 0.5
kappa_sigma = 1.8
F_ret_max = 2.5
t_ff = 0.5
t_end = 0.5
[product]
SFE = [0.3]
t_exp_over_tff = [0.5]
[[benchmarks]]
path = "extract"
name = "bench"
parameters = "bootstrap"
draws = 2
[config.gas]
parameters = "bootstrap"
bootstrap = "extract"
resample = 1
"""


def _study(root):
    """root/study: grid.toml, and extract/ with benchmark.ecsv and an 8-resample bootstrap.ecsv."""
    extract = write_extraction(root / "study" / "extract")
    point = tables.read_benchmark(extract)
    rng = np.random.default_rng(11)
    draws = {k: np.full(8, float(point.get(k, 1.0))) * (1 + 0.02 * rng.normal(size=8))
             for k in INTERVAL_PARAMETERS}  # fmt: skip
    tables.write_bootstrap(extract / tables.BOOTSTRAP_FILE, draws, provenance={})
    (root / "study" / "grid.toml").write_text(GRID_TOML)
    return root / "study"


def test_dry_run_from_another_directory_names_the_grid_files_paths(tmp_path):
    study = _study(tmp_path)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    r = cli("dcaf-sim", "grid", "../study/grid.toml", "--dry-run", "--json", cwd=elsewhere)
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    extract = (study / "extract").resolve()
    assert d["config"]["gas"]["bootstrap"] == str(extract)  # not elsewhere/extract
    (bench,) = [m for m in d["models"] if m["name"] == "bench"]
    assert bench["bootstrap"]["path"] == str(extract)


def test_realization_configs_resolve_in_any_directory(tmp_path, monkeypatch):
    study = _study(tmp_path)
    monkeypatch.chdir(tmp_path)
    g = load_grid(Path("study") / "grid.toml")  # a relative grid path, as typed
    worker_dir = tmp_path / "worker"  # a Dask or batch worker starts wherever it starts
    worker_dir.mkdir()
    monkeypatch.chdir(worker_dir)
    extract = str((study / "extract").resolve())
    tasks = g.tasks()
    assert [t.key for t in tasks] == [
        "SFE0.3_Fret2.5_texp0.5_tff0.5/000", "SFE0.3_Fret2.5_texp0.5_tff0.5/001",
        "bench/000", "bench/001",
    ]  # fmt: skip
    for t in tasks:
        cfg = RunConfig.from_dict(t.config)
        assert cfg.model["bootstrap_resample"] == 1, t.key  # the [config.gas] resample
        assert cfg.model["bootstrap_file"] == extract, t.key


def test_a_bootstrap_realization_resumes_from_any_directory_and_in_a_moved_folder(
    tmp_path, monkeypatch
):
    study = _study(tmp_path)
    task = load_grid(study / "grid.toml").tasks()[-1]  # bench/001: its own bootstrap draw
    run = study / "out" / task.output
    monkeypatch.chdir(tmp_path)  # the worker that started the realization
    stored = json.loads(
        json.dumps(RunConfig.from_dict(task.config).to_dict(relative_to=run.parent))
    )
    assert stored["model"]["bootstrap_file"] == "../../../extract"  # relative to the run file
    deeper = tmp_path / "a" / "b"
    deeper.mkdir(parents=True)
    monkeypatch.chdir(deeper)  # the worker that resumes it starts elsewhere
    check_resumable(run, stored, {}, RunConfig.from_dict(task.config))  # no ValueError
    moved = tmp_path / "moved"
    study.rename(moved)  # the study folder moved as a whole, its grid file read again
    task = load_grid(moved / "grid.toml").tasks()[-1]
    check_resumable(moved / "out" / task.output, stored, {}, RunConfig.from_dict(task.config))


def test_grid_json_names_the_config_paths_relative_to_the_output(tmp_path):
    study = _study(tmp_path)
    record = relative_sources(load_grid(study / "grid.toml").to_dict(), study / "out")
    assert record["config"]["gas"]["bootstrap"] == "../extract"
    assert record["config"]["gas"]["parameters"] == "bootstrap"  # not a path: as written
    (bench,) = [m for m in record["models"] if m["name"] == "bench"]
    assert bench["source"] == "../extract" and bench["bootstrap"]["path"] == "../extract"


def test_a_missing_grid_relative_path_is_named_with_the_grid_file(tmp_path):
    study = _study(tmp_path)
    typo = GRID_TOML.replace('bootstrap = "extract"', 'bootstrap = "extracts"')
    (study / "grid.toml").write_text(typo)
    r = cli("dcaf-sim", "grid", study / "grid.toml", "-o", tmp_path / "out", cwd=tmp_path)
    (line,) = [x for x in r.stderr.splitlines() if "warning" not in x]  # t_end is short
    assert r.returncode == 1 and line.startswith("dcaf-sim grid: error: config "), r.stderr
    assert f"config of grid {study / 'grid.toml'}, model SFE0.3" in line
    assert str(study / "extracts") in line


def test_a_benchmark_that_names_no_extraction_is_named_with_the_grid_file(tmp_path):
    study = _study(tmp_path)
    (study / "grid.toml").write_text(GRID_TOML.replace('path = "extract"', 'path = "extr"'))
    r = cli("dcaf-sim", "grid", study / "grid.toml", "--dry-run", cwd=tmp_path)
    assert r.returncode == 1 and len(r.stderr.splitlines()) == 1, r.stderr
    assert r.stderr.startswith(f"dcaf-sim grid: error: grid {study / 'grid.toml'} benchmarks[0]")
    assert "(path = 'extr'): " in r.stderr and str(study / "extr") in r.stderr
    assert not (tmp_path / "out").exists()
