"""analyze_run and `dcaf-sim analyze` on a RUN.h5 whose answers are known by construction."""

import json
import math

import numpy as np
import pytest
from scipy.spatial.distance import cdist

from dcaf_extract.constants import KMS_PER_PC_PER_MYR
from dcaf_extract.models import plummer
from dcaf_sim import measure
from dcaf_sim.cli import main as cli_main
from dcaf_sim.gas import background as background_mod
from dcaf_sim.measure import analysis
from dcaf_sim.measure.analysis import analyze_run
from dcaf_sim.run import runfile

T_GE, T_FF, T_EXP, RATE = 2.0, 1.0, 1.0, 0.5  # Myr, Myr, Myr, 1/Myr
TIMES = np.arange(0.0, 10.0 + 1e-9, 0.5)
N, A = 1500, 0.5
G = 4.30091e-3  # pc (km/s)^2 / Msun


def _scale(t):
    """Homologous stretch: 1 before t_ge, 1 + RATE (t - t_ge) after."""
    return 1.0 + RATE * max(t - T_GE, 0.0)


def _cluster():
    rng = np.random.default_rng(7)
    pos0 = plummer.sample_positions(N, A, rng)
    r = np.linalg.norm(pos0, axis=1)
    v_rand = rng.normal(size=(N, 3)) * plummer.velocity_dispersion_1d(r, 1000.0, A)[:, None]
    return pos0, v_rand, np.full(N, 100.0 / N)


def _velocity(t, pos0, v_rand):
    if t <= T_GE:  # dispersion grows during formation: the maximum is at t_ge
        return v_rand * (1.0 + 0.1 * t)
    s = _scale(t)  # hot and expanding: 3x the dispersion right after t_ge, cooling as 1/s
    return 3.0 * v_rand / s + (RATE / s) / KMS_PER_PC_PER_MYR * s * pos0


def _write_run(path, times, *, run_config=None, model=None):
    """A RUN.h5 with the stars of :func:`_cluster` at ``times``, static gas 900 Msun."""
    pos0, v_rand, mass = _cluster()
    bg = background_mod.StaticPlummer(900.0, A)
    m = {"t_ge": T_GE, "t_ff": T_FF, "t_exp": T_EXP, "eta_sigma": 0.3, "eta_r": 0.5}
    m.update(M0=900.0, R_pl0=A, **(model or {}))
    runfile.create_run(
        path,
        attrs={
            "config": {"run": {"softening": 0.0, **(run_config or {})}},
            "model": m,
            "background": bg.to_dict(),
            "seed": 7,
        },
    )
    outputs = []
    for i, t in enumerate(times):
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
                "position": _scale(t) * pos0,
                "velocity": _velocity(t, pos0, v_rand),
                "energy": energy,
            }
        )
    runfile.append_outputs(path, outputs, complete=True)
    return path


@pytest.fixture(scope="module")
def run_path(tmp_path_factory):
    path = _write_run(tmp_path_factory.mktemp("run") / "RUN.h5", TIMES)
    pos0, v_rand, mass = _cluster()
    return path, pos0, v_rand, mass, background_mod.StaticPlummer(900.0, A)


def _bound_set(pos, vel, mass, phi_gas):
    """The iterated bound set, vectorised with scipy's distances (not dcaf_sim.measure)."""
    d = cdist(pos, pos)
    np.fill_diagonal(d, np.inf)
    inv = 1.0 / d
    bound = np.ones(len(mass), bool)
    while True:
        v_core = (mass[bound, None] * vel[bound]).sum(0) / mass[bound].sum()
        e = 0.5 * ((vel - v_core) ** 2).sum(1) - G * inv[:, bound] @ mass[bound] + phi_gas
        if np.array_equal(e < 0, bound):
            return bound
        bound = e < 0


def test_analyze_run_known_answers(run_path):
    path, pos0, v_rand, mass, _bg = run_path
    a = analyze_run(path)
    v = a.values
    c0 = measure.density_center(pos0, mass)
    r_h0 = measure.half_mass_radius(pos0, mass, c0)
    np.testing.assert_allclose(a.series["times_myr"], TIMES)
    # homologous stretch: R_h(t) = s(t) R_h0 exactly, so the fit slope is RATE R_h0
    np.testing.assert_allclose(a.series["R_h_pc"], [_scale(t) * r_h0 for t in TIMES], rtol=1e-9)
    assert v["drdt_kms"] == pytest.approx(RATE * r_h0 * KMS_PER_PC_PER_MYR, rel=1e-9)
    # no t_end in the config: the run's end (10 Myr) is t_stop, and the output says so
    assert v["drdt_window_myr"] == [T_GE + T_EXP, 10.0]
    assert v["t_stop_myr"] == 10.0
    assert any("t_stop = 10 Myr" in note for note in v["notes"])
    # sigma_max: the t_ge output (1.2 x v_rand), not the hotter outputs after it
    inside = measure.within(pos0, c0, r_h0)
    var = np.var(1.2 * v_rand[inside], axis=0)
    assert v["sigma_max_1d_kms"] == pytest.approx(np.sqrt(var.mean()), rel=1e-9)
    assert v["sigma_max_3d_kms"] == pytest.approx(np.sqrt(var.sum()), rel=1e-9)
    assert np.nanmax(a.series["sigma_1d_kms"]) > 2 * v["sigma_max_1d_kms"]  # restriction matters
    assert v["n_max_pc3"] == pytest.approx(inside.sum() / (4 / 3 * np.pi * r_h0**3), rel=1e-9)
    assert v["t_cross_ge"] == pytest.approx(
        r_h0 / v["sigma_max_1d_kms"] * 0.9777922216807892, rel=1e-9
    )
    assert v["t_exp_over_tcross"] == pytest.approx(T_EXP / v["t_cross_ge"], rel=1e-12)
    # normalisations by the gas Plummer at t0 (900 Msun, 0.5 pc), written out
    sigma_star = 0.3 * np.sqrt(G * 900.0 / A)
    assert v["sigma_star_1d_kms"] == pytest.approx(sigma_star, rel=1e-12)
    assert v["n_star_pc3"] == pytest.approx((N / 2) / (4 / 3 * np.pi * A**3), rel=1e-12)
    assert v["n_star_stellar_pc3"] == pytest.approx(
        (N / 2) / (4 / 3 * np.pi * (0.5 * A) ** 3), rel=1e-12
    )
    assert v["n_max_over_n_star"] == pytest.approx(8 * v["n_max_over_n_star_stellar"], rel=1e-12)
    # the paper's ratios use the 3-D sigma_max
    assert v["sigma_max_dim"] == "3d"
    assert v["sigma_max_over_sigma_star"] == pytest.approx(np.sqrt(var.sum()) / sigma_star)
    assert v["drdt_over_sigma_max"] == pytest.approx(v["drdt_kms"] / np.sqrt(var.sum()))
    m_star_in = mass[inside].sum()
    m_gas_in = 900.0 * r_h0**3 / (r_h0**2 + A**2) ** 1.5
    assert v["lsf"] == pytest.approx(m_star_in / (m_star_in + m_gas_in), rel=1e-9)
    # bound fraction at t_ge + 2 t_ff = 4 Myr, with the gas potential
    assert v["bound_time_myr"] == 4.0 and v["bound_converged"] is True
    x4, v4 = _scale(4.0) * pos0, _velocity(4.0, pos0, v_rand)
    phi_gas = -G * 900.0 / np.sqrt((x4**2).sum(1) + A**2)
    bound = _bound_set(x4, v4, mass, phi_gas)
    assert 0.05 < bound.mean() < 0.95
    assert v["bound_fraction"] == pytest.approx(mass[bound].sum() / mass.sum(), abs=1e-12)
    # expansion at the end: v = H r + noise with H = RATE / s(10) per Myr
    h_end = RATE / _scale(10.0) * KMS_PER_PC_PER_MYR
    assert v["kappa_Rh_kms"] == pytest.approx(h_end * _scale(10.0) * r_h0, rel=0.1)
    assert v["kappa_Rh_2d_kms"] / a.series["R_h_2d_pc"][-1] == pytest.approx(h_end, rel=0.1)
    r_end = np.linalg.norm(_scale(10.0) * (pos0 - c0), axis=1)
    assert v["v_R_kms"] == pytest.approx(h_end * r_end.mean(), rel=0.1)
    assert v["energy_error_max"] == pytest.approx(1e-6 * (len(TIMES) - 1))
    # every scalar has a unit and a description
    numeric = [k for k, x in v.items() if isinstance(x, int | float) or x is None]
    assert set(numeric) <= set(analysis.COLUMNS)


def test_sigma_max_dim_1d_and_t_stop(run_path):
    path = run_path[0]
    full = analyze_run(path).values
    one = analyze_run(path, sigma_max_dim="1d", t_stop=6.0).values
    assert one["sigma_max_over_sigma_star"] == pytest.approx(
        full["sigma_max_over_sigma_star"] / np.sqrt(3), rel=1e-12
    )
    # t_stop 6 Myr: the window and the end-of-run quantities stop there
    assert one["drdt_window_myr"] == [T_GE + T_EXP, 6.0] and one["t_stop_myr"] == 6.0
    assert one["R_h_end_pc"] == pytest.approx(full["R_h_end_pc"] * _scale(6.0) / _scale(10.0))
    assert one["drdt_over_sigma_max"] == pytest.approx(
        one["drdt_kms"] / one["sigma_max_1d_kms"], rel=1e-12
    )
    with pytest.raises(ValueError, match="sigma_max_dim"):
        analyze_run(path, sigma_max_dim="2d")


def test_incomplete_run_refuses_what_it_did_not_reach(tmp_path):
    """Configured to 10 Myr, outputs only to 3 Myr: nothing past 3 Myr is measured."""
    path = _write_run(tmp_path / "short.h5", TIMES[TIMES <= 3.0], run_config={"t_end": 10.0})
    v = analyze_run(path).values
    assert math.isfinite(v["t_cross_ge"]) and math.isfinite(v["sigma_max_3d_kms"])
    for key in ("bound_fraction", "bound_time_myr", "drdt_kms", "v_R_kms", "R_h_end_pc"):
        assert math.isnan(v[key]), key
    assert v["bound_converged"] is None
    notes = " | ".join(v["notes"])
    assert "bound fraction not measured: t_ge + 2 t_ff = 4 Myr lies past" in notes
    assert "dR_h/dt not measured" in notes and "ends past the run's last output at 3" in notes


def test_run_shorter_than_t_ge(tmp_path, capsys):
    """t_ge = 2.7 Myr, outputs to 2 Myr: no t_ge quantity is taken at 2 Myr instead."""
    path = _write_run(tmp_path / "early.h5", TIMES[TIMES <= 2.0], model={"t_ge": 2.7})
    v = analyze_run(path).values
    for key in ("t_cross_ge", "lsf", "sigma_max_3d_kms", "n_max_over_n_star", "drdt_kms"):
        assert math.isnan(v[key]), key
    assert any("t_ge = 2.7 Myr lies past the run's last output at 2 Myr" in n for n in v["notes"])
    assert any("window 3.7-2 Myr is empty or reversed" in n for n in v["notes"])
    assert cli_main(["analyze", str(path), "--json"]) == 0
    captured = capsys.readouterr()
    d = json.loads(captured.out)
    assert d["t_cross_ge"] is None and d["bound_fraction"] is None
    assert "note: bound fraction not measured" in captured.err


def test_drdt_window_too_few_outputs(run_path):
    v = analyze_run(run_path[0], drdt_window=(9.6, 10.0)).values
    assert math.isnan(v["drdt_kms"]) and v["drdt_window_myr"] == [9.6, 10.0]
    assert any("holds 1 measured outputs, fewer than 3" in n for n in v["notes"])


def test_analyze_cli_json_and_text(run_path, capsys):
    path = run_path[0]
    assert cli_main(["analyze", str(path), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    for key in (
        "t_ge",
        "t_ff",
        "t_cross_ge",
        "t_exp_over_tcross",
        "drdt_kms",
        "sigma_max_1d_kms",
        "sigma_max_3d_kms",
        "sigma_star_1d_kms",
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


def test_text_summary_names_no_window_or_time_it_did_not_use(tmp_path, capsys):
    """A run that ends before t_ge + t_exp: the text says 'not measured', no reversed window."""
    path = _write_run(tmp_path / "short.h5", TIMES[TIMES <= 1.0], model={"t_ge": 5.8})
    assert cli_main(["analyze", str(path)]) == 0
    out = capsys.readouterr().out
    summary = out.strip().splitlines()[-1]
    assert "dR_h/dt not measured; bound fraction not measured" in summary
    assert "see the notes" in summary
    assert "6.8" not in summary and "nan" not in summary  # the window 6.8-1 Myr is not shown
    # a run that has both says where they were taken
    assert cli_main(["analyze", str(_write_run(tmp_path / "full.h5", TIMES))]) == 0
    summary = capsys.readouterr().out.strip().splitlines()[-1]
    assert "dR_h/dt fitted over 3-10 Myr; bound fraction at 4 Myr" in summary
    assert "see the notes" not in summary


def test_the_softening_measured_with_is_the_one_integrated_with():
    """What the integrator reported, else the config read with its integrator's default."""
    from types import SimpleNamespace

    reported = SimpleNamespace(integrator_parameters={"softening_pc": 0.003}, config={})
    assert analysis._softening(reported) == 0.003
    # a ph4 run whose config left the softening out ran with ph4's 0.005 pc, not 0
    omitted = SimpleNamespace(integrator_parameters={}, config={"run": {"integrator": "ph4"}})
    assert analysis._softening(omitted) == 0.005
    petar = SimpleNamespace(integrator_parameters={}, config={"run": {"integrator": "petar"}})
    assert analysis._softening(petar) == 0.0
    given = SimpleNamespace(integrator_parameters={}, config={"run": {"softening": 0.01}})
    assert analysis._softening(given) == 0.01
