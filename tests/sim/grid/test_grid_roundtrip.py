"""A grid model written out as a synthetic series and extracted again gives back its
own parameters, its SFE first (docs/method.md sections 1.5, 1.5.1, 2.4)."""

import pytest

from dcaf_extract import synthetic
from dcaf_extract.models.gasmodel import TwoPhaseGasModel
from dcaf_extract.pipeline import run_extraction
from dcaf_extract.snapshot.series import SnapshotSeries
from dcaf_extract.tables import read_benchmark
from dcaf_sim import grid

T0 = 0.7  # Myr on the simulation clock: the first star
MODEL = {
    "M_star": 300.0, "SFE": 0.15, "F_ret_max": 2.5, "t_ff": 1.0,
    "t_ge_over_tff": 1.0, "t_exp_over_tff": 0.5,
    "eta_sigma": 0.3, "eta_r": 0.5, "kappa_sigma": 1.8,
}  # fmt: skip


@pytest.fixture(scope="module")
def roundtrip(tmp_path_factory):
    model = grid.table2_model(MODEL)
    p = model.params
    gas = TwoPhaseGasModel(
        M0=p["M0"],
        R_pl0=p["R_pl0"],
        t_ge=T0 + p["t_ge"],
        F_ret_max=p["F_ret_max"],
        t_exp=p["t_exp"],
        t0=T0,
    )
    stars = {k: p[k] for k in ("M_star", "eta_r", "eta_sigma", "kappa_sigma")}
    root = tmp_path_factory.mktemp("roundtrip")
    series = synthetic.write_series(
        root / "snapshots",
        layout="starforge",
        gas=gas,
        stars=stars,
        times_myr=synthetic.default_times(gas, 14),
        seed=5,
        n_gas=20000,
    )
    run_extraction(SnapshotSeries.open(root / "snapshots"), root / "extract")
    return p, series, read_benchmark(root / "extract")


def test_extraction_recovers_the_grid_models_sfe(roundtrip):
    p, series, got = roundtrip
    m_star = float(series.births.mass.sum())
    assert m_star == pytest.approx(p["M_star"], rel=0.05)  # the IMF draw stops near M_star
    # SFE = M_* / M0 on both sides: the model's M_star / M_cl, up to the drawn mass
    assert got["SFE"] == pytest.approx(m_star / p["M_cl"], rel=0.02)
    assert got["SFE"] == pytest.approx(p["SFE"], rel=0.02)  # the old M_* / M_gas,region: +12%
    # the gas inside the analysis region is less than the cloud: that ratio is another one
    assert got["SFE_region"] > 1.05 * got["SFE"]
    assert got["M0"] == pytest.approx(p["M0"], rel=0.02)


def test_extraction_recovers_the_grid_models_other_parameters(roundtrip):
    p, _, got = roundtrip
    assert got["t_ff"] == pytest.approx(p["t_ff"], rel=0.02)
    assert got["R_pl0"] == pytest.approx(p["R_pl0"], rel=0.02)
    assert got["F_ret_max"] == pytest.approx(p["F_ret_max"], rel=0.05)
    assert got["eta_r"] == pytest.approx(p["eta_r"], rel=0.1)
    assert got["eta_sigma"] == pytest.approx(p["eta_sigma"], rel=0.1)
