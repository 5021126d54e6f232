"""Run-config validation: every mistake is one ValueError naming the key, before any run."""

import pytest

from dcaf_sim.config import RunConfig, config_from_extract, load_config


def base():
    return {
        "gas": {
            "law": "parameterized",
            "M0": 6000.0,
            "R_pl0": 1.5,
            "t_ge": 1.0,
            "t_exp": 0.5,
            "F_ret_max": 2.5,
        },
        "stars": {"start": "gradual", "mass_total": 1000.0},
        "run": {"t_end": 25.0, "dt_output": 0.25, "seed": 7},
    }


def test_round_trip_and_defaults():
    cfg = RunConfig.from_dict(base())
    assert cfg.stars.eta_r == 0.5 and cfg.stars.eta_sigma == 0.3 and cfg.stars.kappa_sigma == 1.8
    assert cfg.run.integrator == "ph4" and cfg.run.dt_bridge == "auto"
    assert cfg.run.softening_pc == 0.005 and cfg.run.n_outputs == 100
    again = RunConfig.from_dict(cfg.to_dict())
    assert again == cfg


def test_load_toml_resolves_paths(tmp_path):
    table = tmp_path / "gas_table.ecsv"
    table.write_text("# placeholder\n")
    (tmp_path / "run.toml").write_text(
        '[gas]\nlaw = "tabulated"\ntable = "gas_table.ecsv"\nt_ge = 1.0\n'
        '[stars]\nn_stars = 10\nimf = "equal"\n'
        "[run]\nt_end = 1.0\nseed = 1\ndt_bridge = 0.015625\n"
    )
    cfg = load_config(tmp_path / "run.toml")
    assert cfg.gas.table == str(table.resolve())
    assert cfg.run.dt_bridge == 2.0**-6


@pytest.mark.parametrize(
    ("table", "key", "value", "message"),
    [
        ("gas", "R_pl", 1.0, r"\[gas\] unknown key\(s\) R_pl"),
        ("stars", "eta", 0.5, r"\[stars\] unknown key\(s\) eta"),
        ("run", "tend", 3.0, r"\[run\] unknown key\(s\) tend"),
        ("gas", "M0", -5.0, r"\[gas\] M0 must be > 0 \(Msun\)"),
        ("gas", "M0", "6000", r"\[gas\] M0 must be a number \(Msun\)"),
        ("gas", "t_exp", 0.0, r"\[gas\] t_exp must be > 0 \(Myr\)"),
        ("gas", "F_ret_max", 0.5, r"\[gas\] F_ret_max must be >= 1"),
        ("gas", "law", "plummer", r"\[gas\] law must be one of"),
        ("stars", "eta_r", -1.0, r"\[stars\] eta_r must be > 0"),
        ("stars", "n_stars", 2.5, r"\[stars\] n_stars must be an integer"),
        ("stars", "start", "no-such-start", r"\[stars\] start must be one of .*got 'no-such"),
        ("run", "seed", -1, r"\[run\] seed must be >= 0"),
        ("run", "seed", True, r"\[run\] seed must be an integer"),
        ("run", "dt_output", 0.3, r"\[run\] dt_output must be a power of two"),
        ("run", "dt_bridge", 0.01, r"\[run\] dt_bridge must be a power of two"),
        ("run", "dt_bridge", 0.5, r"\[run\] dt_bridge .* must not exceed dt_output"),
        ("run", "t_end", 25.1, r"\[run\] t_end .* must be a multiple of dt_output"),
        ("run", "t_end", 1e300, r"\[run\] t_end \(1e\+300 Myr\) is 4e\+300 outputs of dt_output"),
        ("run", "integrator", "no-such-code", r"\[run\] integrator must be one of .*got 'no-such"),
        ("run", "softening", -0.1, r"\[run\] softening must be >= 0 \(pc\)"),
        ("run", "checkpoint_every", 0, r"\[run\] checkpoint_every must be >= 1"),
    ],
)
def test_bad_values_name_the_key(table, key, value, message):
    d = base()
    d[table][key] = value
    with pytest.raises(ValueError, match=message):
        RunConfig.from_dict(d, source="x.toml")


def test_missing_things():
    d = base()
    del d["gas"]["t_exp"]
    with pytest.raises(ValueError, match=r"\[gas\] needs t_exp"):
        RunConfig.from_dict(d)
    d = base()
    del d["run"]
    with pytest.raises(ValueError, match=r"missing table \[run\]"):
        RunConfig.from_dict(d)
    d = base()
    d["extra"] = {}
    with pytest.raises(ValueError, match=r"unknown key\(s\) extra"):
        RunConfig.from_dict(d)
    d = base()
    d["stars"]["n_stars"] = 100  # kroupa with both
    with pytest.raises(ValueError, match=r"exactly one of mass_total"):
        RunConfig.from_dict(d)
    d = base()
    d["gas"]["F_ret_max"] = 20.0  # f_cal * F_ret_max >= 1: no such Plummer
    with pytest.raises(ValueError, match=r"\[gas\] f_cal \* F_ret_max"):
        RunConfig.from_dict(d)


def test_missing_files(tmp_path):
    d = base()
    d["gas"] = {"law": "tabulated", "table": "nope.ecsv", "t_ge": 1.0}
    with pytest.raises(ValueError, match=r"\[gas\] table file .*nope.ecsv does not exist"):
        RunConfig.from_dict(d, base_dir=tmp_path)
    d = base()
    d["stars"] = {"births": "missing/births.ecsv"}
    with pytest.raises(ValueError, match=r"\[stars\] births file .*does not exist"):
        RunConfig.from_dict(d, base_dir=tmp_path)
    with pytest.raises(ValueError, match=r"config file .*absent.toml does not exist"):
        load_config(tmp_path / "absent.toml")
    (tmp_path / "bad.toml").write_text("[gas\nmodel=1")
    with pytest.raises(ValueError, match=r"bad.toml is not valid TOML"):
        load_config(tmp_path / "bad.toml")


def test_model_specific_keys():
    d = base()
    d["gas"] = {"law": "static", "M0": 100.0, "R_pl0": 1.0, "tau_M": 1.0}
    with pytest.raises(ValueError, match=r"\[gas\] unknown key\(s\) tau_M"):
        RunConfig.from_dict(d)
    d["gas"] = {"law": "static", "M0": 0.0, "R_pl0": 1.0}  # no gas is allowed for static
    d["stars"] = {"start": "virial", "n_stars": 10, "imf": "equal", "mass_total": 10.0}
    cfg = RunConfig.from_dict(d)
    assert cfg.gas.M0 == 0.0
    d["stars"]["eta_r"] = 0.5
    with pytest.raises(ValueError, match=r"\[stars\] eta_r is only used with start = 'gradual'"):
        RunConfig.from_dict(d)
    d = base()
    d["gas"] = {"law": "static", "M0": 100.0, "R_pl0": 1.0}
    with pytest.raises(ValueError, match=r"gradual formation needs t_form_end"):
        RunConfig.from_dict(d)


def test_from_extract(tmp_path, extract_dir):
    bench = extract_dir
    cfg = config_from_extract(tmp_path, gas="parameterized", seed=3, t_end=2.0)
    assert cfg.gas.law == "parameterized"
    assert (cfg.gas.M0, cfg.gas.R_pl0, cfg.gas.t_ge) == (300.0, 1.0, 1.0)
    assert cfg.stars.births == str((tmp_path / "births.ecsv").resolve())
    assert cfg.model["SFE"] == bench["SFE"] and cfg.run.seed == 3
    cfg = config_from_extract(tmp_path, gas="tabulated", t_end=2.0)
    assert cfg.gas.law == "tabulated" and cfg.gas.table.endswith("gas_table.ecsv")

    from dcaf_sim.run import make_background, make_birth_plan

    bg = make_background(cfg.gas)
    assert bg.mass(1.5) == pytest.approx(285.0, rel=1e-12)
    plan = make_birth_plan(cfg, bg)
    assert len(plan) == 50 and plan.id[0] == 100 and plan.total_mass == pytest.approx(100.0)


def test_from_extract_says_what_it_did_without_births(tmp_path, extract_dir, caplog):
    """Before: a lost births.ecsv silently made the stars a constant-rate M_star."""
    (tmp_path / "births.ecsv").unlink()
    with caplog.at_level("WARNING", logger="dcaf_sim.config"):
        cfg = config_from_extract(tmp_path, t_end=2.0)
    assert cfg.stars.births is None and cfg.stars.mass_total == extract_dir["M_star"]
    assert f"{tmp_path} has no births.ecsv: the stars are M_star = " in caplog.text
    caplog.clear()
    with caplog.at_level("WARNING", logger="dcaf_sim.config"):
        config_from_extract(tmp_path, t_end=2.0, births=False)  # asked for: no warning
    assert caplog.text == ""
    with pytest.raises(ValueError, match=r"benchmark\.ecsv is a file: give the directory"):
        config_from_extract(tmp_path / "benchmark.ecsv")


@pytest.mark.parametrize(
    "stars",
    [
        {"start": "virial", "n_stars": 10, "imf": "equal", "mass_total": 10.0},
        {"start": "gradual", "mass_total": 100.0, "t_form_end": 0.5},
    ],
)
def test_round_trip_every_kind(stars):
    d = base()
    d["stars"] = stars
    cfg = RunConfig.from_dict(d)
    assert RunConfig.from_dict(cfg.to_dict()) == cfg


def test_round_trip_with_births(tmp_path, extract_dir):
    cfg = config_from_extract(tmp_path, t_end=2.0)
    assert RunConfig.from_dict(cfg.to_dict()) == cfg
