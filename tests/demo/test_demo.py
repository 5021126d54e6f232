"""The demo runs the whole pipeline end to end, recovers its inputs, and resumes."""

import json

import pytest

from dcaf_sim.demo import DemoSettings, run_demo

TINY_GRID = """
name = "tiny"
realizations = 1
seed = 3
[defaults]
M_star = 30.0
t_ge_over_tff = 1.0
eta_sigma = 0.3
eta_r = 0.5
kappa_sigma = 1.8
t_end = 1.0
[product]
SFE = [0.3]
F_ret_max = [2.5]
t_exp_over_tff = [0.5]
t_ff = [0.5]
"""


@pytest.mark.amuse
@pytest.mark.slow
def test_demo_end_to_end_and_resume(tmp_path):
    grid_file = tmp_path / "tiny_grid.toml"
    grid_file.write_text(TINY_GRID)
    settings = DemoSettings(
        n_gas=4000, n_snapshots=12, M_star=150.0, t_end=1.0, grid=str(grid_file), workers=1
    )
    out = tmp_path / "demo"
    summary = run_demo(out, settings, progress=False)

    # every product is where the summary says, and all ten figures are there
    assert len(summary["files"]["figures"]) == 10
    for figure in summary["files"]["figures"]:
        assert (out / "figures").joinpath(figure.split("/")[-1]).stat().st_size > 10_000
    for name in ("benchmark.ecsv", "gas_table.ecsv", "retention.ecsv", "births.ecsv"):
        assert (out / "extract" / name).is_file()
    assert {p.split("/")[-1] for p in summary["files"]["grid_tables"]} == {
        "grid_results.ecsv",
        "grid_summary.ecsv",
    }
    # the extraction recovers the synthetic run's own parameters (small N: loose tolerances)
    truth, got = summary["truth"], summary["extracted"]
    assert got["F_ret_max"] == pytest.approx(truth["F_ret_max"], rel=0.05)
    assert got["t_ge"] == pytest.approx(truth["t_ge"], abs=1.0)
    assert got["R_pl0"] == pytest.approx(truth["R_pl0"], rel=0.05)
    assert got["M0"] == pytest.approx(truth["M0"], rel=0.05)
    # both benchmark runs were analysed and reached t_end
    for gas in ("tabulated", "parameterized"):
        analysis = json.loads((out / "benchmark" / f"{gas}.analysis.json").read_text())
        assert analysis["times_myr"][-1] == pytest.approx(1.0)
        assert 0.0 <= analysis["bound_fraction"] <= 1.0

    # a re-run resumes: nothing is recomputed
    runs = sorted((out / "benchmark").glob("*.h5")) + sorted((out / "grid").rglob("*.h5"))
    mtimes = {p: p.stat().st_mtime_ns for p in runs}
    snapshot_mtime = (out / "snapshots").stat().st_mtime_ns
    again = run_demo(out, settings, progress=False)
    assert {p: p.stat().st_mtime_ns for p in runs} == mtimes
    assert (out / "snapshots").stat().st_mtime_ns == snapshot_mtime
    assert again["extracted"] == got
