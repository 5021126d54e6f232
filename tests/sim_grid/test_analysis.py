"""analyze_run and `dcaf-sim analyze` on a RUN.h5 whose answers are known by construction."""

import json

import numpy as np
import pytest

from dcaf_extract import plummer
from dcaf_extract.constants import KMS_PER_PC_PER_MYR
from dcaf_sim import measure
from dcaf_sim.cli import main as cli_main

runfile = pytest.importorskip("dcaf_sim.runfile")
background_mod = pytest.importorskip("dcaf_sim.background")

T_GE, T_FF, T_EXP, RATE = 2.0, 1.0, 1.0, 0.5  # Myr, Myr, Myr, 1/Myr
TIMES = np.arange(0.0, 10.0 + 1e-9, 0.5)
N, A = 1500, 0.5


def _scale(t):
    """Homologous stretch: 1 before t_ge, 1 + RATE (t - t_ge) after."""
    return 1.0 + RATE * max(t - T_GE, 0.0)


@pytest.fixture(scope="module")
def run_path(tmp_path_factory):
    rng = np.random.default_rng(7)
    pos0 = plummer.sample_positions(N, A, rng)
    r = np.linalg.norm(pos0, axis=1)
    v_rand = rng.normal(size=(N, 3)) * plummer.velocity_dispersion_1d(r, 1000.0, A)[:, None]
    mass = np.full(N, 100.0 / N)
    bg = background_mod.StaticPlummer(900.0, A)
    path = tmp_path_factory.mktemp("run") / "RUN.h5"
    model = {
        "t_ge": T_GE,
        "t_ff": T_FF,
        "t_exp": T_EXP,
        "eta_sigma": 0.3,
        "eta_r": 0.5,
        "M0": 900.0,
        "R_pl0": A,
    }
    runfile.create_run(
        path,
        attrs={
            "config": {"run": {"softening": 0.0}},
            "model": model,
            "background": bg.to_dict(),
            "seed": 7,
        },
    )
    outputs = []
    for i, t in enumerate(TIMES):
        s = _scale(t)
        if t <= T_GE:  # dispersion grows during formation: the maximum is at t_ge
            vel = v_rand * (1.0 + 0.1 * t)
        else:  # hot and expanding: 3x the dispersion right after t_ge, cooling as 1/s
            vel = 3.0 * v_rand / s + (RATE / s) / KMS_PER_PC_PER_MYR * s * pos0
        energy = {k: 0.0 for k in runfile.ENERGY_FIELDS}
        energy["total_error"] = 1e-6 * i
        outputs.append(
            {
                "index": i,
                "time_myr": t,
                "M_pl": 900.0,
                "R_pl": A,
                "id": np.arange(N),
                "mass": mass,
                "t_birth": np.zeros(N),
                "position": s * pos0,
                "velocity": vel,
                "energy": energy,
            }
        )
    runfile.append_outputs(path, outputs, complete=True)
    return path, pos0, v_rand, mass, bg


def test_analyze_run_known_answers(run_path):
    from dcaf_sim.analysis import analyze_run

    path, pos0, v_rand, mass, bg = run_path
    a = analyze_run(path)
    v = a.values
    c0 = measure.density_center(pos0, mass)
    r_h0 = measure.half_mass_radius(pos0, mass, c0)
    np.testing.assert_allclose(a.series["times_myr"], TIMES)
    # homologous stretch: R_h(t) = s(t) R_h0 exactly, so the fit slope is RATE R_h0
    np.testing.assert_allclose(a.series["R_h_pc"], [_scale(t) * r_h0 for t in TIMES], rtol=1e-9)
    assert v["drdt_kms"] == pytest.approx(RATE * r_h0 * KMS_PER_PC_PER_MYR, rel=1e-9)
    assert v["drdt_window_myr"] == [T_GE + T_EXP, 10.0]
    # sigma_max: the t_ge output (1.2 x v_rand), not the hotter outputs after it
    inside = measure.within(pos0, c0, r_h0)
    sig_ge = measure.sigma_1d(1.2 * v_rand[inside])
    assert v["sigma_max_kms"] == pytest.approx(sig_ge, rel=1e-9)
    assert np.nanmax(a.series["sigma_1d_kms"]) > 2 * sig_ge  # so the restriction matters
    assert v["n_max_pc3"] == pytest.approx(inside.sum() / (4 / 3 * np.pi * r_h0**3), rel=1e-9)
    assert v["t_cross_ge"] == pytest.approx(r_h0 / sig_ge * 0.9777922216807892, rel=1e-9)
    assert v["texp_over_tcross"] == pytest.approx(T_EXP / v["t_cross_ge"], rel=1e-12)
    assert v["sigma_star_kms"] == pytest.approx(measure.sigma_star(0.3, 900.0, A), rel=1e-12)
    assert v["n_star_pc3"] == pytest.approx(3 * N / (8 * np.pi * (0.5 * A) ** 3), rel=1e-12)
    m_star_in = mass[inside].sum()
    m_gas_in = plummer.enclosed_mass(r_h0, 900.0, A)
    assert v["lsf"] == pytest.approx(m_star_in / (m_star_in + m_gas_in), rel=1e-9)
    # bound fraction at t_ge + 2 t_ff = 4 Myr, with the gas potential
    assert v["bound_time_myr"] == 4.0
    s = _scale(4.0)
    vel4 = 3.0 * v_rand / s + (RATE / s) / KMS_PER_PC_PER_MYR * s * pos0
    expect = measure.bound_fraction(
        s * pos0, vel4, mass, gas_potential=bg.potential(s * pos0, 4.0)
    )
    assert v["bound_fraction"] == pytest.approx(expect.mass_fraction, abs=1e-12)
    # expansion at the end: v = H r + noise with H = RATE / s(10) per Myr
    h_end = RATE / _scale(10.0) * KMS_PER_PC_PER_MYR
    assert v["kappa_Rh_kms"] == pytest.approx(h_end * _scale(10.0) * r_h0, rel=0.1)
    assert v["kappa_Rh_2d_kms"] / a.series["R_h_2d_pc"][-1] == pytest.approx(h_end, rel=0.1)
    r_end = np.linalg.norm(_scale(10.0) * (pos0 - c0), axis=1)
    assert v["v_R_kms"] == pytest.approx(h_end * r_end.mean(), rel=0.1)
    assert v["energy_error_max"] == pytest.approx(1e-6 * (len(TIMES) - 1))


def test_analyze_cli_json_and_text(run_path, capsys):
    path = run_path[0]
    assert cli_main(["analyze", str(path), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    for key in (
        "t_ge",
        "t_ff",
        "t_cross_ge",
        "texp_over_tcross",
        "drdt_kms",
        "sigma_max_kms",
        "sigma_star_kms",
        "n_max_pc3",
        "n_star_pc3",
        "lsf",
        "bound_fraction",
        "v_R_kms",
        "kappa_Rh_kms",
        "vR_over_sigma",
        "times_myr",
        "R_h_pc",
    ):
        assert key in d, key
    assert len(d["times_myr"]) == len(d["R_h_pc"]) == len(TIMES)
    assert isinstance(d["v_R_kms"], float) and isinstance(d["kappa_Rh_kms"], float)
    assert len(d["v_R_kms_series"]) == len(TIMES)
    assert d["v_R_kms_series"][-1] == pytest.approx(d["v_R_kms"], rel=1e-12)
    assert cli_main(["analyze", str(path), "--drdt-window", "5", "8"]) == 0
    text = capsys.readouterr().out
    assert "drdt_kms" in text and "5-8 Myr" in text


def test_analyze_cli_missing_file(tmp_path, capsys):
    assert cli_main(["analyze", str(tmp_path / "nope.h5")]) == 1
    assert "nope.h5" in capsys.readouterr().err
