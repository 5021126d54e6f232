"""dcaf_sim.gas.background: every gas background against analytic Plummer values."""

import json

import numpy as np
import pytest
from scipy.integrate import quad

from dcaf_extract.constants import G_PC_KMS2_PER_MSUN as G
from dcaf_extract.models import plummer
from dcaf_extract.models.gasmodel import TwoPhaseGasModel
from dcaf_sim.gas.background import (
    DecayingPlummer,
    ParameterizedPlummer,
    StaticPlummer,
    TabulatedPlummer,
    background_from_dict,
    from_benchmark,
    from_gas_table,
    work_rate,
)
from dcaf_sim.gas.tabulated import TabulatedLaw

BENCH = {"M0": 4000.0, "R_pl0": 1.2, "t_ge": 1.5, "F_ret_max": 2.5, "t_exp": 0.8}


def _models():
    param = from_benchmark(BENCH)
    t = np.linspace(0.0, 4.0, 9)
    return {
        "static": StaticPlummer(3000.0, 0.7),
        "decaying": DecayingPlummer(3000.0, 0.7, 1.0, 0.5),
        "parameterized": param,
        "tabulated": TabulatedPlummer(t, 1000.0 + 200.0 * t, 0.5 + 0.3 * t**1.5, after="hold"),
        # the same table continued past its end (4 Myr) by the two-phase model of BENCH
        "tabulated_continued": TabulatedPlummer(
            t, 1000.0 + 200.0 * t, 0.5 + 0.3 * t**1.5, continuation=param
        ),
    }


MODELS = _models()
# times away from every kink, so derivatives are smooth there
TIMES = {
    "static": (0.0, 3.0),
    "decaying": (0.5, 1.7),
    "parameterized": (0.7, 2.4),
    "tabulated": (0.3, 2.2),
    "tabulated_continued": (4.3, 4.6),
}


@pytest.fixture(params=sorted(MODELS))
def model(request):
    return request.param, MODELS[request.param]


def test_acceleration_is_minus_gradient_of_potential(model, rng):
    name, bg = model
    pos = rng.normal(scale=1.0, size=(20, 3))
    h = 1e-5
    for t in TIMES[name]:
        grad = np.empty_like(pos)
        for k in range(3):
            step = np.zeros(3)
            step[k] = h
            grad[:, k] = (bg.potential(pos + step, t) - bg.potential(pos - step, t)) / (2 * h)
        np.testing.assert_allclose(bg.acceleration(pos, t), -grad, rtol=1e-6, atol=1e-9)


def test_potential_and_enclosed_mass_are_plummer(model, rng):
    name, bg = model
    pos = rng.normal(size=(10, 3))
    r = np.linalg.norm(pos, axis=1)
    for t in TIMES[name]:
        m, a = bg.mass(t), bg.scale_radius(t)
        np.testing.assert_allclose(bg.potential(pos, t), -G * m / np.sqrt(r**2 + a**2), rtol=1e-13)
        np.testing.assert_allclose(
            bg.enclosed_mass(r, t), m * r**3 / (r**2 + a**2) ** 1.5, rtol=1e-13
        )
        np.testing.assert_allclose(bg.enclosed_mass(1e6, t), m, rtol=1e-10)
        np.testing.assert_allclose(bg.density(r, t), plummer.density(r, m, a), rtol=1e-13)


def test_dphi_dt_matches_centred_difference(model, rng):
    name, bg = model
    pos = rng.normal(size=(10, 3))
    h = 1e-6
    for t in TIMES[name]:
        numeric = (bg.potential(pos, t + h) - bg.potential(pos, t - h)) / (2 * h)
        np.testing.assert_allclose(bg.dphi_dt(pos, t), numeric, rtol=1e-6, atol=1e-9)


def test_timescale_matches_numerical_rates(model):
    name, bg = model
    h = 1e-6
    for t in TIMES[name]:
        dm = (bg.mass(t + h) - bg.mass(t - h)) / (2 * h)
        dr = (bg.scale_radius(t + h) - bg.scale_radius(t - h)) / (2 * h)
        expected = min(
            bg.mass(t) / abs(dm) if abs(dm) > 1e-9 else np.inf,
            bg.scale_radius(t) / abs(dr) if abs(dr) > 1e-9 else np.inf,
        )
        if np.isinf(expected):
            assert np.isinf(bg.timescale(t))
        else:
            np.testing.assert_allclose(bg.timescale(t), expected, rtol=1e-5)
    assert np.shape(bg.timescale(np.array(TIMES[name]))) == (2,)


def test_round_trip_through_dict_and_json(model, rng):
    _, bg = model
    d = json.loads(json.dumps(bg.to_dict()))
    again = background_from_dict(d)
    assert type(again.law) is type(bg.law) and type(again.profile) is type(bg.profile)
    assert again == bg
    pos = rng.normal(size=(5, 3))
    for t in (0.0, 0.9, 1.6, 3.3, 10.0):
        np.testing.assert_array_equal(again.potential(pos, t), bg.potential(pos, t))


def test_work_rate_integrates_to_potential_change(model):
    name, bg = model
    pos = np.array([[0.3, 0.4, -0.2], [1.5, 0.0, 0.7]])
    mass = np.array([0.5, 2.0])
    t1, t2 = TIMES[name]
    work, _ = quad(
        lambda t: work_rate(bg, pos, mass, t),
        t1,
        t2,
        epsabs=1e-10,
        points=[p for p in bg.breakpoints if t1 < p < t2] or None,
    )
    np.testing.assert_allclose(
        work, np.sum(mass * bg.potential_change(pos, t1, t2)), rtol=1e-7, atol=1e-10
    )


def test_static_analytic_values():
    bg = StaticPlummer(1000.0, 2.0)
    assert bg.potential(np.zeros(3), 5.0) == pytest.approx(-G * 1000.0 / 2.0, rel=1e-14)
    acc = bg.acceleration(np.array([2.0, 0.0, 0.0]), 0.0)
    np.testing.assert_allclose(acc, [-G * 1000.0 * 2.0 / 8.0**1.5, 0, 0], rtol=1e-14)
    assert bg.enclosed_mass(2.0 * plummer.HALF_MASS_OVER_SCALE, 0.0) == pytest.approx(500.0)
    assert np.isinf(bg.timescale(1.0))
    assert np.all(bg.dphi_dt(np.ones((3, 3)), 1.0) == 0.0)


def test_decaying_exponential_and_instant_removal():
    slow = DecayingPlummer(1000.0, 1.0, t_ge=2.0, tau_M=0.5)
    assert slow.mass(1.0) == 1000.0
    assert slow.mass(2.0) == 1000.0
    assert slow.mass(2.5) == pytest.approx(1000.0 / np.e, rel=1e-14)
    assert slow.scale_radius(7.0) == 1.0
    assert slow.timescale(3.0) == pytest.approx(0.5)
    assert np.isinf(slow.timescale(1.0))

    instant = DecayingPlummer(1000.0, 1.0, t_ge=2.0, tau_M=0.0)
    assert instant.mass(2.0) == 1000.0
    assert instant.mass(2.0 + 1e-12) == 0.0
    x = np.array([[0.5, 0.0, 0.0]])
    assert instant.potential(x, 2.0 + 1e-9)[0] == 0.0
    assert instant.acceleration(x, 2.1)[0, 0] == 0.0
    # the jump is in potential_change (work), not in the rate
    assert instant.dphi_dt(x, 2.0)[0] == 0.0
    jump = instant.potential_change(x, 1.9, 2.1)[0]
    assert jump == pytest.approx(G * 1000.0 / np.sqrt(1.25), rel=1e-14)
    assert instant.breakpoints == (2.0,)


def test_parameterized_uses_run_clock_from_t0():
    model = TwoPhaseGasModel(M0=2000.0, R_pl0=1.0, t_ge=3.0, F_ret_max=2.0, t_exp=1.0, t0=2.0)
    bg = ParameterizedPlummer(model)
    t = np.array([0.0, 0.4, 1.0, 1.5, 4.0])
    np.testing.assert_allclose(bg.scale_radius(t), model.scale_radius(t + 2.0), rtol=1e-15)
    assert bg.scale_radius(0.0) == 1.0
    assert bg.law.t_ge == 1.0
    assert bg.scale_radius(1.0) == pytest.approx(model.R_pl_ge)
    # expansion after t_ge: e-folding t_exp
    assert bg.scale_radius(2.0) / bg.scale_radius(1.0) == pytest.approx(np.e, rel=1e-12)
    assert bg.timescale(1.5) == pytest.approx(1.0)
    # collapse: R = R0 sqrt(1 - t/tau) => R/|dR/dt| = 2 (tau - t)
    assert bg.timescale(0.5) == pytest.approx(2 * (model.tau_col - 0.5), rel=1e-12)
    d = bg.to_dict()
    assert d["t_ge"] == 1.0 and "t0" not in d
    assert background_from_dict(d).scale_radius(1.7) == pytest.approx(bg.scale_radius(1.7))


def test_from_benchmark_matches_gas_model():
    bg = from_benchmark({**BENCH, "tau_col": 99.0, "SFE": 0.3})  # extra columns ignored
    ref = TwoPhaseGasModel(**BENCH)
    t = np.linspace(0.0, 4.0, 17)
    np.testing.assert_allclose(bg.scale_radius(t), ref.scale_radius(t), rtol=1e-15)
    np.testing.assert_allclose(bg.mass(t), ref.mass(t), rtol=1e-15)
    with pytest.raises(ValueError, match="t_exp"):
        from_benchmark({k: v for k, v in BENCH.items() if k != "t_exp"})
    # the extraction's calibration shell is used when the row has one
    other = from_benchmark({**BENCH, "f_cal": 0.25})
    assert other.scale_radius(BENCH["t_ge"]) == pytest.approx(
        TwoPhaseGasModel(**BENCH, f_cal=0.25).R_pl_ge, rel=1e-14
    )
    assert other.scale_radius(BENCH["t_ge"]) != pytest.approx(bg.scale_radius(BENCH["t_ge"]))


def test_tabulated_reproduces_parameterized_sampled_finely(rng):
    param = from_benchmark(BENCH)
    grid = np.linspace(0.0, 5.0, 4001)
    tab = from_gas_table(
        {"t": grid, "M_pl": param.mass(grid), "R_pl": param.scale_radius(grid)}, after="hold"
    )
    pos = rng.normal(size=(50, 3))
    for t in rng.uniform(0.0, 5.0, size=20):
        np.testing.assert_allclose(tab.scale_radius(t), param.scale_radius(t), rtol=2e-6)
        np.testing.assert_allclose(tab.potential(pos, t), param.potential(pos, t), rtol=2e-6)
        np.testing.assert_allclose(
            tab.acceleration(pos, t), param.acceleration(pos, t), rtol=5e-6, atol=1e-12
        )
        np.testing.assert_allclose(tab.timescale(t), param.timescale(t), rtol=2e-3)


def test_tabulated_interpolates_linearly_and_holds():
    tab = TabulatedPlummer([0.0, 1.0, 3.0], [100.0, 300.0, 100.0], [1.0, 2.0, 4.0], after="hold")
    assert tab.mass(0.5) == pytest.approx(200.0)
    assert tab.scale_radius(2.0) == pytest.approx(3.0)
    assert tab.mass(-1.0) == 100.0 and tab.mass(10.0) == 100.0
    assert tab.scale_radius(10.0) == 4.0
    assert tab.mass_rate(0.5) == pytest.approx(200.0)
    assert tab.mass_rate(1.0) == pytest.approx(-100.0)  # right-hand segment at a node
    assert tab.mass_rate(3.5) == 0.0 and tab.radius_rate(-0.5) == 0.0
    assert np.isinf(tab.timescale(5.0))
    single = TabulatedPlummer([0.0], [50.0], [1.0], after="hold")
    assert single.mass(3.0) == 50.0 and np.isinf(single.timescale(3.0))


@pytest.mark.parametrize(
    ("factory", "match"),
    [
        (lambda: StaticPlummer(-1.0, 1.0), "mass"),
        (lambda: StaticPlummer(1.0, 0.0), "scale_radius"),
        (lambda: StaticPlummer(1.0, float("nan")), "scale_radius"),
        (lambda: DecayingPlummer(1.0, 1.0, -1.0, 1.0), "t_ge"),
        (lambda: DecayingPlummer(1.0, 1.0, 1.0, -0.1), "tau_M"),
        (lambda: ParameterizedPlummer.from_parameters(**{**BENCH, "M0": 0.0}), "M0"),
        (lambda: ParameterizedPlummer.from_parameters(**{**BENCH, "t_exp": -1.0}), "t_exp"),
        (
            lambda: ParameterizedPlummer.from_parameters(**{**BENCH, "F_ret_max": 0.5}),
            "F_ret_max",
        ),
        (lambda: ParameterizedPlummer("not a model"), "TwoPhaseGasModel"),
        (lambda: TabulatedPlummer([0.0, 0.0], [1.0, 1.0], [1.0, 1.0]), "increasing"),
        (lambda: TabulatedPlummer([0.0, 1.0], [1.0, -1.0], [1.0, 1.0]), "M_pl"),
        (lambda: TabulatedPlummer([0.0, 1.0], [1.0, 1.0], [1.0, 0.0]), "R_pl"),
        (lambda: TabulatedPlummer([0.0, np.inf], [1.0, 1.0], [1.0, 1.0]), "column t"),
        (lambda: TabulatedPlummer([0.0, 1.0], [1.0], [1.0, 1.0]), "length"),
        (lambda: TabulatedPlummer([0.0, 1.0], [1.0, 1.0], [1.0, 1.0]), "after = 'hold'"),
        (lambda: TabulatedPlummer([0.0], [1.0], [1.0], after="clamp"), "after"),
        (
            lambda: TabulatedPlummer([0.0], [1.0], [1.0], continuation={**BENCH, "tau": 1}),
            "tau",
        ),
        (lambda: from_gas_table({"t": [0.0], "M_pl": [1.0]}), "R_pl"),
        (lambda: background_from_dict({"law": "nope"}), "law"),
        (lambda: background_from_dict({"law": "static", "M0": 1.0}), "R_pl0"),
        (
            lambda: background_from_dict({"law": "static", "M0": 1.0, "R_pl0": 1.0, "t_exp": 1.0}),
            "t_exp",
        ),
    ],
)
def test_bad_parameters_raise_naming_them(factory, match):
    with pytest.raises(ValueError, match=match):
        factory()


def test_positions_must_be_three_vectors():
    with pytest.raises(ValueError, match="positions"):
        StaticPlummer(1.0, 1.0).potential(np.ones((4, 2)), 0.0)


def _write_extract(directory, t, m_pl, r_pl, bench=None):
    from dcaf_extract import tables

    prov = tables.make_provenance(inputs=[], options={})
    tables.write_gas_table(
        directory / "gas_table.ecsv", t=t, M_pl=m_pl, R_pl=r_pl, S=m_pl / m_pl[0], provenance=prov
    )
    if bench is not None:
        row = {
            **bench, "tau_col": 1.0, "t_ff": 1.0, "M_star": 100.0, "SFE": 0.025,
            "R_pl_star": 0.6, "sigma0": 1.0, "kappa_sigma": 1.8, "eta_r": 0.5,
            "eta_sigma": 0.3, "N_star": 200,
        }  # fmt: skip
        tables.write_benchmark(directory / "benchmark.ecsv", row, provenance=prov)
    return directory / "gas_table.ecsv"


def test_tabulated_from_a_gas_table_file(tmp_path):
    """background_from_dict reads gas_table.ecsv through dcaf_extract.tables."""
    t = np.array([0.0, 0.5, 1.0, 2.0])
    path = _write_extract(tmp_path, t, 1000.0 + 10 * t, 1.0 + t)
    with pytest.raises(ValueError, match=r"benchmark\.ecsv beside the gas table"):
        background_from_dict({"law": "tabulated", "table": str(path)})
    bg = background_from_dict({"law": "tabulated", "table": str(path), "after": "hold"})
    assert isinstance(bg.law, TabulatedLaw)
    assert bg.scale_radius(1.5) == pytest.approx(2.5)
    assert bg.mass(0.25) == pytest.approx(1002.5)
    assert bg.scale_radius(7.0) == 3.0
    assert background_from_dict(bg.to_dict()) == bg


def test_tabulated_continues_by_the_benchmark_beside_it(tmp_path):
    """Past its end the table follows the fitted model's own evolution, from its last row."""
    t = np.linspace(0.0, 3.0, 13)
    r_table = 1.0 + 0.4 * t  # a table that ends at 3 Myr, past t_ge = 1.5, at R_pl = 2.2 pc
    path = _write_extract(tmp_path, t, np.full_like(t, 3800.0), r_table, bench=BENCH)
    bg = background_from_dict({"law": "tabulated", "table": str(path)})
    assert bg.law.after == "parameterized" and bg.law.table_end == 3.0
    # continuous at the end, then R_pl e-folds every t_exp = 0.8 Myr at constant mass
    assert bg.scale_radius(3.0) == pytest.approx(2.2, rel=1e-12)
    for dt in (0.3, 0.8, 4.0):
        assert bg.scale_radius(3.0 + dt) == pytest.approx(2.2 * np.exp(dt / 0.8), rel=1e-12)
        assert bg.mass(3.0 + dt) == pytest.approx(3800.0, rel=1e-12)
    assert bg.radius_rate(4.0) == pytest.approx(bg.scale_radius(4.0) / 0.8, rel=1e-12)
    # by 25 Myr the gas has gone: the centre's potential is 1e-12 of what holding leaves
    held = background_from_dict({"law": "tabulated", "table": str(path), "after": "hold"})
    centre = np.zeros((1, 3))
    assert held.potential(centre, 25.0)[0] == pytest.approx(-G * 3800.0 / 2.2, rel=1e-12)
    assert abs(bg.potential(centre, 25.0)[0] / held.potential(centre, 25.0)[0]) < 1e-10
    # the run file's record (to_dict) keeps the choice, the model and where the table ended
    d = json.loads(json.dumps(bg.to_dict()))
    assert d["after"] == "parameterized" and d["table_end_myr"] == 3.0
    assert d["continuation"]["t_exp"] == BENCH["t_exp"]
    assert background_from_dict(d) == bg
    assert background_from_dict(d).scale_radius(9.0) == bg.scale_radius(9.0)


def test_tabulated_ending_before_t_ge_continues_the_collapse():
    """A table that stops during the collapse follows the model's collapse, then expansion."""
    param = from_benchmark(BENCH)  # t_ge = 1.5 Myr
    t = np.linspace(0.0, 1.0, 5)
    r_table = 1.1 * param.scale_radius(t)  # 10% off the model, so the anchoring shows
    bg = TabulatedPlummer(t, param.mass(t), r_table, continuation=param)
    for tt in (1.2, 1.5, 2.5):
        assert bg.scale_radius(tt) == pytest.approx(1.1 * param.scale_radius(tt), rel=1e-12)
    assert 1.5 in bg.breakpoints


def test_tabulated_after_error_refuses_past_the_table():
    bg = TabulatedPlummer([0.0, 2.0], [100.0, 80.0], [1.0, 1.5], after="error")
    assert bg.mass(2.0) == 80.0
    with pytest.raises(ValueError, match=r"gas table ends at 2 Myr .* t = 2\.5 Myr"):
        bg.potential(np.zeros((1, 3)), 2.5)
