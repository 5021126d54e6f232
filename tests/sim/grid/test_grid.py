"""Grid expansion: the paper preset, the grid file, seeds, the dry-run CLI."""

import json

import numpy as np
import pytest

from dcaf_extract.constants import G_PC_KMS2_PER_MSUN as G
from dcaf_extract.constants import MYR_PER_PC_PER_KMS
from dcaf_sim import grid
from dcaf_sim.cli import main as cli_main
from dcaf_sim.config import RunConfig


def test_paper_table2_expands_to_144_models_of_10():
    g = grid.preset("paper-table2")
    assert len(g.models) == 144
    assert g.n_realizations == 1440
    tasks = g.tasks()
    assert len(tasks) == 1440
    assert len({t.key for t in tasks}) == 1440
    assert len({t.seed for t in tasks}) == 1440
    assert len({t.output for t in tasks}) == 1440
    combos = {
        (
            m.params["SFE"],
            m.params["F_ret_max"],
            m.params["t_exp"] / m.params["t_ff"],
            m.params["t_ff"],
        )
        for m in g.models
    }
    assert len(combos) == 144
    assert {c[0] for c in combos} == {0.05, 0.15, 0.3, 0.5}
    assert {c[1] for c in combos} == {1.5, 2.5, 4.0}
    assert {round(c[2], 12) for c in combos} == {0.1, 0.5, 1.0}
    assert {c[3] for c in combos} == {0.5, 1.0, 3.0, 10.0}


def test_table2_relations():
    for m in grid.preset("paper-table2").models:
        p = m.params
        assert p["M_star"] == 1000.0
        assert p["M_cl"] == pytest.approx(1000.0 / p["SFE"], rel=1e-12)
        assert p["M0"] == p["M_cl"]
        assert p["t_ge"] == pytest.approx(p["t_ff"], rel=1e-12)
        # uniform sphere of M_cl, radius R_cl: free-fall time sqrt(3 pi / (32 G rho)) = t_ff
        rho = p["M_cl"] / (4.0 / 3.0 * np.pi * p["R_cl"] ** 3)
        t_ff = np.sqrt(3 * np.pi / (32 * G * rho)) * MYR_PER_PC_PER_KMS
        assert t_ff == pytest.approx(p["t_ff"], rel=1e-10)
        assert p["R_pl0"] == pytest.approx(0.6083 * p["R_cl"], rel=2e-4)
        assert p["R_pl_star"] == pytest.approx(0.5 * p["R_pl0"], rel=1e-12)
        assert (p["eta_sigma"], p["eta_r"], p["kappa_sigma"]) == (0.3, 0.5, 1.8)
        # each model runs to 25 Myr or to its bound fraction's t_ge + 2 t_ff if later
        assert p["t_end"] == (30.0 if p["t_ff"] == 10.0 else 25.0)
        assert p["t_end"] >= p["t_ge"] + 2 * p["t_ff"]
        assert not m.short_of()
    # one value by hand: SFE 0.05, t_ff 1 Myr -> M_cl = 2e4 Msun, R_cl = 4.18 pc
    assert grid.cloud_radius(2.0e4, 1.0) == pytest.approx(4.178, rel=1e-3)


def test_run_length_auto_and_too_short():
    base = {
        "M_star": 100.0, "SFE": 0.2, "F_ret_max": 2.0, "t_ge_over_tff": 1.0,
        "t_exp_over_tff": 0.5, "eta_sigma": 0.3, "eta_r": 0.5, "kappa_sigma": 1.8,
    }  # fmt: skip
    # auto: the later of 25 Myr and t_ge + 2 t_ff, rounded up to the output cadence
    m = grid.table2_model({**base, "t_ff": 9.1, "t_end": "auto"}, dt_output=0.5)
    assert m.params["t_end"] == 27.5  # 3 x 9.1 = 27.3 -> 27.5
    assert grid.table2_model({**base, "t_ff": 2.0, "t_end": "auto"}).params["t_end"] == 25.0
    # a number is taken as given, and what it does not reach is said
    g = grid.grid_from_dict({"models": [{**base, "t_ff": 10.0, "t_end": 25.0, "name": "x"}]})
    assert g.models[0].params["t_end"] == 25.0
    assert g.models[0].short_of() == ["bound fraction at 30 Myr"]
    assert g.short_runs() == [
        "model x: t_end = 25 Myr is before its bound fraction at 30 Myr; that will not be "
        'measured (t_end = "auto" runs long enough)'
    ]
    d = g.to_dict()["models"][0]
    assert d["measurement_times_myr"]["bound fraction"] == 30.0
    assert d["not_reached"] == ["bound fraction at 30 Myr"]
    # the cadence of [config.run] is the one auto rounds to
    g = grid.grid_from_dict(
        {"models": [{**base, "t_ff": 9.1, "t_end": "auto"}], "config": {"run": {"dt_output": 1.0}}}
    )
    assert g.models[0].params["t_end"] == 28.0
    assert g.tasks()[0].config["run"]["t_end"] == 28.0
    with pytest.raises(ValueError, match="t_end must be a number"):
        grid.table2_model({**base, "t_ff": 1.0, "t_end": "long"})


def test_seeds_depend_only_on_physics_and_index():
    g = grid.preset("paper-table2")
    m = g.models[17]
    seeds = m.seeds()
    # the same model alone in another grid file, named differently: same seeds
    p = m.params
    g2 = grid.grid_from_dict(
        {
            "realizations": 10,
            "models": [
                {
                    "name": "other",
                    "M_star": 1000.0,
                    "SFE": p["SFE"],
                    "F_ret_max": p["F_ret_max"],
                    "t_ff": p["t_ff"],
                    "t_ge_over_tff": 1.0,
                    "t_exp": p["t_exp"],
                    "eta_sigma": 0.3,
                    "eta_r": 0.5,
                    "kappa_sigma": 1.8,
                    "t_end": 5.0,
                }
            ],
        }
    )
    assert g2.models[0].seeds() == seeds
    assert grid.preset("paper-table2").models[17].seeds() == seeds  # stable re-expansion
    assert g2.models[0].seeds(base_seed=1) != seeds
    assert all(0 <= s < 2**63 for s in seeds)
    assert len(set(seeds)) == 10


def test_grid_file_models_product_and_run_table(tmp_path):
    f = tmp_path / "g.toml"
    f.write_text(
        'name = "mine"\nrealizations = 2\n'
        "[defaults]\nM_star = 200.0\nt_ge_over_tff = 1.0\neta_sigma = 0.3\neta_r = 0.5\n"
        "kappa_sigma = 1.8\nt_end = 4.0\nF_ret_max = 2.5\n"
        "[product]\nSFE = [0.1, 0.3]\nt_exp_over_tff = [0.5]\nt_ff = [1.0, 2.0]\n"
        '[[models]]\nname = "extra"\nSFE = 0.2\nt_exp = 0.3\nt_ff = 1.5\nrealizations = 3\n'
        '[config.run]\nintegrator = "ph4"\n[config.stars]\nimf = "equal"\n'
    )
    g = grid.load_grid(f)
    assert [m.realizations for m in g.models] == [2, 2, 2, 2, 3]
    assert g.models[-1].name == "extra"
    assert g.models[-1].params["t_exp"] == 0.3
    t = g.tasks()[-1]
    assert t.output == "runs/extra/002.h5"
    assert t.config["run"]["integrator"] == "ph4"
    assert t.config["stars"]["imf"] == "equal"
    assert t.config["stars"]["mass_total"] == 200.0  # merged, not replaced
    assert t.config["run"]["seed"] == t.seed


def test_grid_file_errors_name_the_problem(tmp_path):
    with pytest.raises(ValueError, match="SFE"):
        grid.grid_from_dict(
            {
                "models": [
                    {
                        "M_star": 1.0,
                        "F_ret_max": 2.0,
                        "t_ff": 1.0,
                        "t_ge": 1.0,
                        "t_exp": 1.0,
                        "eta_sigma": 0.3,
                        "eta_r": 0.5,
                        "kappa_sigma": 1.8,
                    }
                ]
            }
        )
    with pytest.raises(ValueError, match="unknown parameter"):
        grid.grid_from_dict({"models": [{"M_star": 1.0, "SFE": 0.1, "bogus": 1}]})
    with pytest.raises(ValueError, match="no models"):
        grid.grid_from_dict({"name": "x"})
    bad = tmp_path / "bad.toml"
    bad.write_text("name = \n")
    with pytest.raises(ValueError, match=r"bad\.toml"):
        grid.load_grid(bad)


MODEL = {"M_star": 100.0, "SFE": 0.1, "F_ret_max": 2.0, "t_ff": 1.0, "t_ge": 1.0,
         "t_exp": 1.0, "eta_sigma": 0.3, "eta_r": 0.5, "kappa_sigma": 1.8}  # fmt: skip


@pytest.mark.parametrize(
    ("grid_keys", "model_keys", "problem"),
    [
        ({}, {"M_star": "100"}, r"models\[0\]: parameter 'M_star' must be a number, got '100'"),
        ({}, {"SFE": True}, r"models\[0\]: parameter 'SFE' must be a number, got True"),
        ({"realizations": "2"}, {}, r"grid <dict>: realizations must be an integer, got '2'"),
        ({"realizations": 2.5}, {}, r"grid <dict>: realizations must be an integer, got 2\.5"),
        ({}, {"realizations": 1.5}, r"models\[0\]: realizations must be an integer, got 1\.5"),
        ({"seed": "7"}, {}, r"grid <dict>: seed must be an integer, got '7'"),
    ],
)
def test_grid_values_of_the_wrong_type_are_refused(grid_keys, model_keys, problem):
    """Before: "100" and "2" were converted, 2.5 realizations silently became 2."""
    with pytest.raises(ValueError, match=problem):
        grid.grid_from_dict({**grid_keys, "models": [{**MODEL, **model_keys}]})
    assert grid.grid_from_dict({"models": [MODEL]}).n_realizations == 1


def test_benchmark_model_from_extraction_outdir(tmp_path, capsys):
    from astropy.table import Table

    row = {
        "F_ret_max": 2.0,
        "t_ge": 3.0,
        "t_exp": 1.2,
        "tau_col": 5.0,
        "t_ff": 2.5,
        "M_star": 800.0,
        "SFE": 0.2,
        "R_pl0": 3.0,
        "M0": 4000.0,
        "R_pl_star": 1.1,
        "sigma0": 1.0,
        "f_cal": 0.2,
        "kappa_sigma": 1.5,
        "eta_r": 0.4,
        "eta_sigma": 0.25,
        "N_star": 1500,
    }
    Table(rows=[list(row.values())], names=list(row)).write(tmp_path / "benchmark.ecsv")
    f = tmp_path / "g.toml"
    f.write_text('realizations = 2\n[[benchmarks]]\npath = "."\nname = "sf"\n')
    m = grid.load_grid(f).models[0]
    assert m.name == "sf"
    assert m.params["M0"] == 4000.0 and m.params["R_pl0"] == 3.0
    assert m.params["t_exp"] == 1.2 and m.params["R_pl_star"] == 1.1
    task = grid.load_grid(f).tasks()[1]
    assert task.output == "runs/sf/001.h5"
    assert task.config["gas"]["f_cal"] == 0.2
    assert RunConfig.from_dict(task.config).to_dict()["gas"]["f_cal"] == 0.2
    # the dry run lists it without a cluster radius (before: "R_cl=nan pc")
    capsys.readouterr()
    assert cli_main(["grid", str(f), "--dry-run"]) == 0
    line = next(x for x in capsys.readouterr().out.splitlines() if x.startswith("  sf:"))
    assert " R_cl=- R_pl0=3 pc M0=4000 Msun " in line and "nan" not in line


def test_dry_run_json_cli(capsys):
    assert cli_main(["grid", "--preset", "paper-table2", "--dry-run", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["n_models"] == 144 and d["n_realizations"] == 1440
    m = d["models"][0]
    for k in ("M_cl", "R_cl", "R_pl0", "M0", "t_ge", "t_exp", "seeds"):
        assert k in m
    assert len(m["seeds"]) == 10
    assert m["not_reached"] == [] and m["t_end"] >= m["measurement_times_myr"]["bound fraction"]


def test_dry_run_says_how_long_each_model_runs(tmp_path, capsys):
    assert cli_main(["grid", "--preset", "paper-table2", "--dry-run"]) == 0
    out = capsys.readouterr()
    line = next(x for x in out.out.splitlines() if "SFE0.5_Fret4_texp1_tff10:" in x)
    assert "to t_end=30 Myr (bound fraction at 30)" in line
    assert "warning" not in out.err
    f = tmp_path / "g.toml"
    f.write_text(
        "[defaults]\nM_star = 100.0\nt_ge_over_tff = 1.0\neta_sigma = 0.3\neta_r = 0.5\n"
        "kappa_sigma = 1.8\nF_ret_max = 2.0\nSFE = 0.2\nt_exp_over_tff = 0.5\nt_end = 2.0\n"
        "[product]\nt_ff = [0.5, 1.0]\n"
    )
    assert cli_main(["grid", str(f), "--dry-run"]) == 0
    err = capsys.readouterr().err
    assert "SFE0.2_Fret2_texp0.5_tff1: t_end = 2 Myr is before its bound fraction at 3 Myr" in err
    assert "tff0.5" not in err


def test_demo_preset_is_small():
    g = grid.preset("paper-demo")
    assert g.n_realizations <= 16
    assert all(m.params["M_star"] <= 200 for m in g.models)
    assert all(m.params["t_end"] >= m.params["t_ge"] + 2 * m.params["t_ff"] for m in g.models)


def test_every_preset_task_is_a_valid_run_config():
    for name in grid.PRESETS:
        for t in grid.preset(name).tasks():
            c = RunConfig.from_dict(t.config)
            assert c.seed == t.seed
            assert c.to_dict()["gas"]["M0"] == t.params["M0"]
