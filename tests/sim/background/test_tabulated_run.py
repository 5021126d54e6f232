"""A tabulated benchmark run that outlives its gas table (docs/method.md section 2.1.1)."""

import json

import numpy as np
import pytest

from dcaf_extract import tables
from dcaf_sim.config import RunConfig, config_from_extract
from dcaf_sim.measure.analysis import analyze_run
from dcaf_sim.run import run_model
from dcaf_sim.run.runfile import read_run

pytestmark = pytest.mark.amuse

BENCH = {
    "F_ret_max": 2.0, "t_ge": 0.5, "t_exp": 0.4, "tau_col": 1.0, "t_ff": 0.5,
    "M_star": 15.0, "SFE": 0.05, "R_pl0": 1.0, "M0": 300.0, "R_pl_star": 0.5,
    "sigma0": 0.3, "kappa_sigma": 1.8, "eta_r": 0.5, "eta_sigma": 0.3, "N_star": 30,
}  # fmt: skip


def test_tabulated_run_continues_by_the_fitted_model(tmp_path):
    prov = tables.make_provenance(inputs=[], options={})
    tables.write_benchmark(tmp_path / "benchmark.ecsv", BENCH, provenance=prov)
    t = np.linspace(0.0, 1.0, 5)  # the table ends at 1 Myr, the run goes to 2 Myr
    r_table = np.array([1.0, 0.9, 0.8, 1.0, 1.3])
    tables.write_gas_table(
        tmp_path / "gas_table.ecsv",
        t=t,
        M_pl=np.full(5, 300.0),
        R_pl=r_table,
        S=np.ones(5),
        provenance=prov,
    )
    cfg = config_from_extract(tmp_path, gas="tabulated", seed=2, t_end=2.0).to_dict()
    cfg["stars"].update(n_stars=30, imf="equal", mass_total=15.0)
    out = run_model(RunConfig.from_dict(cfg), tmp_path / "RUN.h5")
    run = read_run(out)
    record = json.loads(run.attrs["background"])
    assert record["after"] == "parameterized" and record["table_end_myr"] == 1.0
    assert record["continuation"]["t_exp"] == 0.4
    # the gas the run saw: the table, then R_pl e-folding every 0.4 Myr from 1.3 pc
    times, radii = run.background_table["time_myr"], run.background_table["R_pl"]
    past = times > 1.0
    assert past.sum() >= 4
    np.testing.assert_allclose(radii[past], 1.3 * np.exp((times[past] - 1.0) / 0.4), rtol=1e-12)
    np.testing.assert_allclose(run.background_table["M_pl"], 300.0, rtol=1e-12)
    # the analysis has the series' t_exp and says where the table ended
    v = analyze_run(run).values
    assert v["t_exp"] == 0.4 and v["gas_table_end_myr"] == 1.0
    assert np.isfinite(v["t_exp_over_tcross"])
    assert any("the gas table ends at 1 Myr" in note for note in v["notes"])
