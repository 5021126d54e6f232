"""End to end: synthetic series from the writer, in STARFORGE and TORCH layouts, through
``dcaf-extract run``; the tables give back the parameters the series was written with."""

import numpy as np
import pytest

from dcaf_extract import tables
from dcaf_extract.cli import main as cli_main
from dcaf_extract.models.gasmodel import TwoPhaseGasModel
from dcaf_extract.synthetic import StarFormation, write_series

T0, DT = 0.5, 0.2
GAS = TwoPhaseGasModel(M0=4000.0, R_pl0=1.5, t_ge=T0 + 2.0, F_ret_max=2.5, t_exp=1.2, t0=T0)
TIMES = T0 + DT * np.arange(-1, 20)  # 21 snapshots, t_ge on one of them
STARS = StarFormation(M_star=1500.0, eta_r=0.5, eta_sigma=0.3, kappa_sigma=1.8)
LAYOUT_ARGS = {
    # the default region (90% stellar-mass radius over the series): two reads per snapshot
    "starforge": [],
    # a given region: one read per snapshot (the AMR files are the slow ones to read)
    "torch": ["--region-radius", "6"],
}


def _extract(layout, base):
    written = write_series(
        base / "snaps", layout=layout, gas=GAS, stars=STARS, times_myr=TIMES, seed=11, n_gas=40_000
    )
    out = base / "out"
    rc = cli_main(["run", str(base / "snaps"), "-o", str(out), "--quiet", *LAYOUT_ARGS[layout]])
    assert rc == 0
    return written, out


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Both layouts written from the same seed and extracted (once per module)."""
    return {layout: _extract(layout, tmp_path_factory.mktemp(layout)) for layout in LAYOUT_ARGS}


@pytest.mark.parametrize("layout", sorted(LAYOUT_ARGS))
def test_parameters_recovered(runs, layout):
    written, out = runs[layout]
    b = tables.read_benchmark(out)
    g = tables.read_gas_table(out)
    truth = GAS.scale_radius(TIMES[1:])
    np.testing.assert_allclose(g["t"], TIMES[1:] - T0, atol=1e-9)
    # every snapshot: the series ends at R_pl = 2.9 R_pl0, before the regime where every
    # retention shell lies deep inside R_pl and R_pl, S become degenerate (gasfit)
    assert truth.max() < 3 * GAS.R_pl0
    np.testing.assert_allclose(g["R_pl"], truth, rtol=0.02)
    assert b["R_pl0"] == pytest.approx(GAS.R_pl0, rel=0.02)
    assert b["M0"] == pytest.approx(GAS.M0, rel=0.02)
    assert b["F_ret_max"] == pytest.approx(GAS.F_ret_max, rel=0.03)
    assert abs(b["t_ge"] - (GAS.t_ge - T0)) <= DT + 1e-9
    assert b["t_exp"] == pytest.approx(GAS.t_exp, rel=0.10)
    assert b["eta_r"] == pytest.approx(STARS.eta_r, rel=0.05)
    assert b["eta_sigma"] == pytest.approx(STARS.eta_sigma, rel=0.05)
    assert b["kappa_sigma"] == pytest.approx(STARS.kappa_sigma, abs=0.15)
    # exact up to the files' precision (STARFORGE plot files store float32 masses)
    stored = written.births.mass.astype(np.float32 if layout == "starforge" else float)
    rtol = 1e-12 if layout == "torch" else 1e-6  # float32 file masses, converted units
    assert b["M_star"] == pytest.approx(np.sum(stored.astype(float)), rel=rtol)
    assert b["N_star"] == written.births.n >= 2000
    births = tables.read_births(out)
    order = np.argsort(births["id"])
    assert np.array_equal(births["id"][order], np.sort(written.births.id))
    np.testing.assert_allclose(births["mass"].sum(), np.sum(stored.astype(float)), rtol=rtol)


def test_layouts_agree(runs):
    a, b = (tables.read_benchmark(runs[layout][1]) for layout in ("starforge", "torch"))
    for key, rel in (
        ("R_pl0", 0.02),
        ("M0", 0.02),
        ("F_ret_max", 0.03),
        ("t_exp", 0.10),
        ("eta_r", 0.05),
        ("eta_sigma", 0.05),
    ):
        assert a[key] == pytest.approx(b[key], rel=rel), key
    assert a["kappa_sigma"] == pytest.approx(b["kappa_sigma"], abs=0.15)
    assert a["t_ge"] == pytest.approx(b["t_ge"], abs=DT + 1e-9)
    assert a["M_star"] == pytest.approx(b["M_star"], rel=1e-6)  # float32 vs float64 files
