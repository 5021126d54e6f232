"""Every command-line option applies (and is recorded) or is refused with one line."""

import pytest

from dcaf_sim.integrators.petar import petar_available
from dcaf_sim.run.runfile import read_run

from .conftest import cli


@pytest.mark.amuse
def test_run_options_apply_over_the_config_and_are_recorded(run_toml, tmp_path):
    out = tmp_path / "x.h5"
    r = cli("dcaf-sim", "run", run_toml, "--seed", 5, "--t-end", 0.25, "-o", out, "--no-progress")
    assert r.returncode == 0, r.stderr
    data = read_run(out)
    assert data.config["run"]["seed"] == 5 and data.attrs["seed"] == 5  # config says 42
    assert data.config["run"]["t_end"] == 0.25 and data.n_outputs == 3  # config says 2
    assert data.times[-1] == 0.25
    r = cli("dcaf-sim", "run", run_toml, "--dt-output", 0.0625, "--t-end", 0.125, "-o",
            tmp_path / "y.h5", "--no-progress")  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert read_run(tmp_path / "y.h5").n_outputs == 3


def test_run_refuses_what_a_config_decides_and_names_the_flag(run_toml, tmp_path):
    r = cli("dcaf-sim", "run", run_toml, "--gas", "tabulated", "-o", tmp_path / "x.h5")
    assert r.returncode == 1 and r.stderr.startswith("dcaf-sim run: error: --gas: applies to")
    r = cli("dcaf-sim", "run", run_toml, "--t-end", 0.3, "-o", tmp_path / "x.h5")
    assert r.returncode == 1
    assert "with --t-end 0.3: [run] t_end (0.3 Myr) must be a multiple of dt_output" in r.stderr
    assert not (tmp_path / "x.h5").exists()


@pytest.mark.amuse
@pytest.mark.petar
def test_integrator_option_applies_over_the_config(run_toml, tmp_path):
    out = tmp_path / "p.h5"
    r = cli("dcaf-sim", "run", run_toml, "--integrator", "petar", "--t-end", 0.25, "-o", out,
            "--no-progress")  # fmt: skip
    assert r.returncode == 0, r.stderr
    data = read_run(out)
    # the config names no integrator (ph4 by default); the option made it PeTar
    assert data.config["run"]["integrator"] == "petar" and data.attrs["integrator"] == "petar"
    assert data.integrator_parameters["code"] == "petar"  # the worker that ran was PeTar's
    assert data.complete and data.times[-1] == 0.25


def test_integrator_option_without_petar_fails_in_one_line(run_toml, tmp_path):
    if petar_available():
        pytest.skip("amuse-petar is installed: the PeTar run above applies the option")
    r = cli("dcaf-sim", "run", run_toml, "--integrator", "petar", "-o", tmp_path / "p.h5")
    # the config says ph4; the option made it PeTar, which is not installed here
    assert r.returncode == 1 and "[run] integrator = 'petar'" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and not (tmp_path / "p.h5").exists()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--preset", "paper-demo", "--json", "-o", "g"], "--json: only used with --dry-run"),
        (["--preset", "paper-demo", "--dry-run", "--cores", "4"], "--cores: only used with"),
        (["--preset", "paper-demo", "--dry-run", "-o", "g"], "--output: --dry-run only"),
        (["--preset", "paper-demo", "--dry-run", "--workers", "2"], "--workers: --dry-run"),
    ],
)
def test_grid_refuses_options_that_would_change_nothing(args, message, tmp_path):
    r = cli("dcaf-sim", "grid", *args, cwd=tmp_path)
    assert r.returncode == 1 and message in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and not (tmp_path / "g").exists()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--static", "--t-exp", "3"], "--t-exp: not used with --static"),
        (["--layout", "torch", "--n-gas", "100"], "--n-gas: only used with the STARFORGE"),
        (["--n-files", "2"], "--n-files: only used with --layout starforge-multi"),
        (["-o", "other"], "give the output directory once"),
    ],
)
def test_synth_refuses_options_that_would_change_nothing(args, message, tmp_path):
    r = cli("dcaf-extract", "synth", tmp_path / "s", *args, "--n-snapshots", 3)
    assert r.returncode == 1 and message in r.stderr, r.stderr
    assert not (tmp_path / "s").exists()
