"""The demo runs the whole pipeline end to end, recovers its inputs, and resumes."""

import json

import pytest

from dcaf_extract.fits.births import free_fall_time
from dcaf_sim.cli.demo import DemoSettings, run_demo

#: Relative tolerances of the recovered parameters at the test's size (4000 gas
#: particles, 12 snapshots, 150 Msun of stars): about three times the scatter measured
#: over seeds 1-3 (docs/benchmarks.md).
TOLERANCES = {
    "F_ret_max": 0.08,
    "M0": 0.04,
    "R_pl0": 0.04,
    "M_star": 0.03,
    "t_exp": 0.06,
    "eta_r": 0.15,
    "eta_sigma": 0.1,
}
#: Snapshot spacing of the test's series (12 snapshots to 9 Myr), the resolution of t_ge.
SNAPSHOT_SPACING_MYR = 0.8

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
    # the extraction recovers the planted parameters within the tolerances of
    # docs/benchmarks.md ("The demo's extraction at the test's size")
    truth, got = summary["truth"], summary["extracted"]
    for key, rel in TOLERANCES.items():
        assert got[key] == pytest.approx(truth[key], rel=rel), key
    assert got["kappa_sigma"] == pytest.approx(truth["kappa_sigma"], abs=0.2)
    assert got["t_ge"] == pytest.approx(truth["t_ge"], abs=SNAPSHOT_SPACING_MYR)
    assert got["SFE"] == pytest.approx(truth["M_star"] / truth["M0"], rel=0.05)
    assert got["t_ff"] == pytest.approx(free_fall_time(truth["R_pl0"], truth["M0"]), rel=0.06)
    # both benchmark runs reached t_end = 1 Myr, before t_ge = 4 Myr: what needs t_ge or
    # later is not measured, and the analysis says so instead of taking it at 1 Myr
    for gas in ("tabulated", "parameterized"):
        analysis = json.loads((out / "benchmark" / f"{gas}.analysis.json").read_text())
        assert analysis["times_myr"][-1] == pytest.approx(1.0)
        assert analysis["t_exp"] == pytest.approx(got["t_exp"], rel=1e-12)
        for key in ("bound_fraction", "t_cross_ge", "sigma_max_3d_kms", "drdt_kms"):
            assert analysis[key] is None, (gas, key)
        assert any("lies past the run's last output at 1 Myr" in n for n in analysis["notes"])
    assert json.loads((out / "benchmark" / "tabulated.analysis.json").read_text())[
        "gas_table_end_myr"
    ] == pytest.approx(truth["t_ge"] + 2 * truth["t_exp"])  # the series' end, since t0

    # a re-run resumes: nothing is recomputed
    runs = sorted((out / "benchmark").glob("*.h5")) + sorted((out / "grid").rglob("*.h5"))
    mtimes = {p: p.stat().st_mtime_ns for p in runs}
    snapshot_mtime = (out / "snapshots").stat().st_mtime_ns
    again = run_demo(out, settings, progress=False)
    assert {p: p.stat().st_mtime_ns for p in runs} == mtimes
    assert (out / "snapshots").stat().st_mtime_ns == snapshot_mtime
    assert again["extracted"] == got
