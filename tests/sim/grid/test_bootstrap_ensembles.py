"""Ensembles that carry the extraction's uncertainty (docs/method.md section 1.7)."""

import json
import math

import numpy as np
import pytest

from dcaf_extract import tables
from dcaf_extract.tables.schema import INTERVAL_PARAMETERS
from dcaf_sim.config import RunConfig, config_from_extract
from dcaf_sim.config import bootstrap_draws as bd
from dcaf_sim.grid import grid_from_dict

POINT = {
    "F_ret_max": 2.0,
    "t_ge": 1.0,
    "t_exp": 0.5,
    "tau_col": 1.5,
    "t_ff": 1.0,
    "M_star": 60.0,
    "SFE": 0.2,
    "R_pl0": 1.0,
    "M0": 300.0,
    "R_pl_star": 0.5,
    "sigma0": 0.3,
    "kappa_sigma": 1.8,
    "eta_r": 0.5,
    "eta_sigma": 0.3,
    "N_star": 30,
    "f_cal": 0.1,
}
N_RESAMPLES = 40


def write_bootstrap_extraction(outdir, *, bad_rows=()):
    """benchmark.ecsv and a bootstrap.ecsv of N_RESAMPLES draws scattered about it."""
    outdir.mkdir(parents=True, exist_ok=True)
    prov = tables.make_provenance(inputs=[], options={}, extra={})
    tables.write_benchmark(outdir / "benchmark.ecsv", POINT, provenance=prov)
    rng = np.random.default_rng(5)
    draws = {}
    for k in INTERVAL_PARAMETERS:
        base = POINT.get(k, 1.0)
        draws[k] = base * (1 + 0.05 * rng.normal(size=N_RESAMPLES))
    draws["F_ret_max"] = np.clip(draws["F_ret_max"], 1.0, 9.0)
    for j in bad_rows:
        draws["t_exp"][j] = np.nan  # a resample whose t_exp fit failed
    tables.write_bootstrap(outdir / tables.BOOTSTRAP_FILE, draws, provenance=prov)
    return outdir, tables.read_bootstrap(outdir)


def _config(extract, **gas):
    return {
        "gas": {
            "law": "parameterized",
            "parameters": "bootstrap",
            "bootstrap": str(extract),
            **gas,
        },
        "stars": {"mass_total": 60.0},
        "run": {"t_end": 1.0, "seed": 7},
        "model": {"M0": 300.0},
    }


def test_a_config_runs_one_resample(tmp_path):
    extract, draws = write_bootstrap_extraction(tmp_path / "x", bad_rows=(3,))
    cfg = RunConfig.from_dict(_config(extract, resample=5), base_dir=tmp_path)
    for k in bd.GAS_KEYS:
        assert getattr(cfg.gas, k) == pytest.approx(draws[k][5], rel=1e-12), k
    for k in bd.STAR_KEYS:
        assert getattr(cfg.stars, k) == pytest.approx(draws[k][5], rel=1e-12), k
    assert cfg.model["bootstrap_resample"] == 5
    assert cfg.model["M0"] == pytest.approx(draws["M0"][5])  # what analyze reads is what ran
    assert cfg.gas.t_ff == pytest.approx(draws["t_ff"][5])
    # without resample: drawn from the seed, the same for the same seed, never a bad row
    picks = [
        RunConfig.from_dict(
            {**_config(extract), "run": {"t_end": 1.0, "seed": s}}, base_dir=tmp_path
        ).model["bootstrap_resample"]
        for s in range(60)
    ]
    again = RunConfig.from_dict(_config(extract), base_dir=tmp_path).model["bootstrap_resample"]
    assert again == picks[7] and 3 not in picks and len(set(picks)) > 20
    # a value the config gives is kept
    cfg = RunConfig.from_dict(_config(extract, resample=5, M0=1234.0), base_dir=tmp_path)
    assert cfg.gas.M0 == 1234.0 and cfg.gas.R_pl0 == pytest.approx(draws["R_pl0"][5])
    # the resolved config round-trips as a plain one (what a run file stores)
    d = json.loads(json.dumps(cfg.to_dict()))
    assert "parameters" not in d["gas"] and RunConfig.from_dict(d).gas == cfg.gas


@pytest.mark.parametrize(
    ("gas", "message"),
    [
        ({"resample": 3}, "not a usable row"),
        ({"resample": 400}, "not a usable row"),
        ({"resample": "first"}, "must be an integer"),
        ({"law": "tabulated"}, 'needs law = "parameterized"'),
        ({"bootstrap": None}, "needs bootstrap"),
        ({"parameters": "drawn"}, "parameters must be one of"),
    ],
)
def test_bad_bootstrap_configs_name_the_key(tmp_path, gas, message):
    extract, _ = write_bootstrap_extraction(tmp_path / "x", bad_rows=(3,))
    d = _config(extract)
    d["gas"].update(gas)
    if gas.get("bootstrap", "") is None:
        del d["gas"]["bootstrap"]
    with pytest.raises(ValueError, match=message) as err:
        RunConfig.from_dict(d, base_dir=tmp_path, source="run.toml")
    assert "run.toml" in str(err.value) and "[gas]" in str(err.value)


def test_resample_without_bootstrap_is_refused(tmp_path):
    d = {
        "gas": {"law": "static", "M0": 1.0, "R_pl0": 1.0, "resample": 2},
        "stars": {"mass_total": 10.0, "start": "virial"},
        "run": {"t_end": 1.0, "seed": 1},
    }
    with pytest.raises(ValueError, match='resample needs parameters = "bootstrap"'):
        RunConfig.from_dict(d, base_dir=tmp_path)


def test_from_extract_with_bootstrap_parameters(tmp_path):
    extract, draws = write_bootstrap_extraction(tmp_path / "x")
    cfg = config_from_extract(extract, parameters="bootstrap", seed=11, births=False)
    j = cfg.model["bootstrap_resample"]
    assert cfg.gas.t_exp == pytest.approx(draws["t_exp"][j])
    assert cfg.stars.eta_sigma == pytest.approx(draws["eta_sigma"][j])
    assert cfg.model["SFE"] == pytest.approx(draws["SFE"][j])
    point = config_from_extract(extract, seed=11, births=False)
    assert point.gas.t_exp == POINT["t_exp"] and "bootstrap_resample" not in point.model
    with pytest.raises(ValueError, match="parameterized"):
        config_from_extract(extract, gas="tabulated", parameters="bootstrap")


def test_grid_benchmark_draws(tmp_path):
    extract, draws = write_bootstrap_extraction(tmp_path / "x")
    d = {
        "realizations": 6,
        "benchmarks": [
            {
                "path": str(extract),
                "name": "b",
                "parameters": "bootstrap",
                "draws": 3,
                "t_end": 1.0,
            }
        ],
    }
    grid = grid_from_dict(d)
    tasks = grid.tasks()
    resamples = grid.models[0].bootstrap["resamples"]
    assert len(set(resamples)) == 3
    assert [t.config["model"]["bootstrap_draw"] for t in tasks] == [0, 1, 2, 0, 1, 2]
    assert len({t.seed for t in tasks}) == 6  # each draw run with its own N-body seeds
    for t in tasks:
        cfg = RunConfig.from_dict(t.config, base_dir=tmp_path)
        j = resamples[t.config["model"]["bootstrap_draw"]]
        assert cfg.gas.M0 == pytest.approx(draws["M0"][j])
        assert cfg.stars.kappa_sigma == pytest.approx(draws["kappa_sigma"][j])
    # the choice depends on the model, not on what else the grid holds
    other = grid_from_dict(
        {
            **d,
            "models": [
                {
                    "SFE": 0.1,
                    "F_ret_max": 2.0,
                    "t_ff": 1.0,
                    "t_ge_over_tff": 1.0,
                    "t_exp_over_tff": 0.5,
                    "M_star": 100.0,
                    "eta_sigma": 0.3,
                    "eta_r": 0.5,
                    "kappa_sigma": 1.8,
                }
            ],
        }
    )
    assert next(m for m in other.models if m.name == "b").bootstrap["resamples"] == resamples
    with pytest.raises(ValueError, match="draws must lie"):
        grid_from_dict({**d, "benchmarks": [{**d["benchmarks"][0], "draws": 7}]})
    with pytest.raises(ValueError, match="unknown key"):
        grid_from_dict({**d, "benchmarks": [{**d["benchmarks"][0], "resamples": 3}]})


def test_spread_components_recover_known_spreads():
    rng = np.random.default_rng(8)
    k, r = 400, 4
    shift = rng.normal(scale=2.0, size=k)  # parameter spread 2
    values = shift[:, None] + rng.normal(scale=1.0, size=(k, r))  # N-body scatter 1
    groups = np.repeat(np.arange(k), r)
    total, nbody, params = bd.spread_components(values.ravel(), groups)
    assert nbody == pytest.approx(1.0, rel=0.05)
    assert params == pytest.approx(2.0, rel=0.1)
    assert total == pytest.approx(math.sqrt(5.0), rel=0.06)
    # no parameter spread: the between-draw part is (close to) nothing
    flat = rng.normal(size=(k, r))
    _, nbody, params = bd.spread_components(flat.ravel(), groups)
    assert nbody == pytest.approx(1.0, rel=0.05) and params < 0.15
    # one value per draw: the two cannot be told apart
    _, nbody, params = bd.spread_components(rng.normal(size=10), np.arange(10))
    assert math.isnan(nbody) and math.isnan(params)


def test_grid_summary_reports_both_spreads(tmp_path):
    from dcaf_sim.grid.engine import GridReport
    from dcaf_sim.grid.tables import build_tables

    extract, _ = write_bootstrap_extraction(tmp_path / "x")
    grid = grid_from_dict(
        {
            "realizations": 8,
            "models": [
                {
                    "SFE": 0.1,
                    "F_ret_max": 2.0,
                    "t_ff": 1.0,
                    "t_ge_over_tff": 1.0,
                    "t_exp_over_tff": 0.5,
                    "M_star": 100.0,
                    "eta_sigma": 0.3,
                    "eta_r": 0.5,
                    "kappa_sigma": 1.8,
                    "name": "plain",
                    "t_end": 1.0,
                }
            ],
            "benchmarks": [
                {
                    "path": str(extract),
                    "name": "b",
                    "parameters": "bootstrap",
                    "draws": 4,
                    "t_end": 1.0,
                }
            ],
        }
    )
    tasks = grid.tasks()
    rng = np.random.default_rng(9)
    results = {}
    for t in tasks:
        d = t.config["model"].get("bootstrap_draw")
        offset = 0.0 if d is None else 3.0 * d  # the draws differ by a lot
        results[t.key] = {"drdt_kms": offset + rng.normal(scale=0.1), "R_h_end_pc": 1.0}
    report = GridReport(results=results, failed={})
    res_table, summary = build_tables(tasks, report)
    assert list(res_table["bootstrap_draw"][8:]) == [0, 1, 2, 3] * 2
    assert np.all(np.isnan(res_table["bootstrap_draw"][:8]))
    row = {n: summary[n][1] for n in summary.colnames}
    assert row["n_draws"] == 4
    mine = [results[t.key]["drdt_kms"] for t in tasks[8:]]
    _, nbody, params = bd.spread_components(mine, [0, 1, 2, 3] * 2)
    assert row["drdt_kms_std_nbody"] == nbody and row["drdt_kms_std_params"] == params
    assert 0.02 < nbody < 0.3  # the 0.1 put in, from four pairs
    assert row["drdt_kms_std_params"] == pytest.approx(np.std([0, 3, 6, 9], ddof=1), rel=0.05)
    plain = {n: summary[n][0] for n in summary.colnames}
    assert plain["drdt_kms_std_params"] == 0.0
    assert plain["drdt_kms_std_nbody"] == pytest.approx(plain["drdt_kms_std"])
    assert summary["drdt_kms_std_params"].unit == summary["drdt_kms_mean"].unit
    assert "not documented" not in summary["drdt_kms_std_nbody"].description


@pytest.mark.amuse
def test_a_bootstrap_ensemble_runs_from_the_cli_and_reports_both_spreads(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    from astropy.table import Table

    bin_dir = Path(sys.executable).parent
    write_bootstrap_extraction(tmp_path / "extract")
    (tmp_path / "grid.toml").write_text(
        'name = "boot"\nrealizations = 4\n[[benchmarks]]\npath = "extract"\nname = "b"\n'
        'parameters = "bootstrap"\ndraws = 2\nt_end = 0.5\n[config.run]\ndt_output = 0.125\n'
    )
    out = tmp_path / "out"
    done = subprocess.run(
        [bin_dir / "dcaf-sim", "grid", tmp_path / "grid.toml", "-o", out, "--no-progress"],
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    summary = Table.read(out / "grid_summary.ecsv", format="ascii.ecsv")
    assert summary["n_draws"][0] == 2 and summary["n_complete"][0] == 4
    for col in ("R_h_end_pc_std_nbody", "R_h_end_pc_std_params"):
        assert np.isfinite(summary[col][0]) and summary[col][0] >= 0, col
    runs = sorted((out / "runs" / "b").glob("*.h5"))
    assert len(runs) == 4
    done = subprocess.run(
        [bin_dir / "dcaf-sim", "analyze", *runs, "--json"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    report = json.loads(done.stdout)
    assert report["n_groups"] == 2 and len(report["runs"]) == 4
    # settings common to the runs are reported once, not averaged
    for key in ("t_end", "n_outputs", "t_stop_myr"):
        assert key not in report["measurements"], key
    assert report["settings"]["t_end"] == pytest.approx(0.5)
    assert report["settings"]["n_outputs"] == 5  # t = 0, 0.125, ..., 0.5
    r_h = report["measurements"]["R_h_end_pc"]
    assert r_h["n"] == 4 and r_h["std_nbody"] is not None and r_h["std_params"] is not None
    # the same numbers as the grid's summary, which groups the runs by the same draws
    assert r_h["std_nbody"] == pytest.approx(summary["R_h_end_pc_std_nbody"][0], rel=1e-9)
    assert r_h["std_params"] == pytest.approx(summary["R_h_end_pc_std_params"][0], abs=1e-12)
