"""dcaf_sim.background: every gas background against analytic Plummer values."""

import json

import numpy as np
import pytest
from scipy.integrate import quad

from dcaf_extract import plummer
from dcaf_extract.constants import G_PC_KMS2_PER_MSUN as G
from dcaf_extract.gasmodel import TwoPhaseGasModel
from dcaf_sim.background import (
    DecayingPlummer,
    ParameterizedPlummer,
    StaticPlummer,
    TabulatedPlummer,
    background_from_dict,
    from_benchmark,
    from_gas_table,
    work_rate,
)

BENCH = {"M0": 4000.0, "R_pl0": 1.2, "t_ge": 1.5, "F_ret_max": 2.5, "t_exp": 0.8}


def _models():
    param = from_benchmark(BENCH)
    t = np.linspace(0.0, 4.0, 9)
    return {
        "static": StaticPlummer(3000.0, 0.7),
        "decaying": DecayingPlummer(3000.0, 0.7, 1.0, 0.5),
        "parameterized": param,
        "tabulated": TabulatedPlummer(t, 1000.0 + 200.0 * t, 0.5 + 0.3 * t**1.5),
    }


MODELS = _models()
# times away from every kink, so derivatives are smooth there
TIMES = {
    "static": (0.0, 3.0),
    "decaying": (0.5, 1.7),
    "parameterized": (0.7, 2.4),
    "tabulated": (0.3, 2.2),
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
    assert type(again) is type(bg)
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
    assert bg.t_ge == 1.0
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
    tab = from_gas_table({"t": grid, "M_pl": param.mass(grid), "R_pl": param.scale_radius(grid)})
    pos = rng.normal(size=(50, 3))
    for t in rng.uniform(0.0, 5.0, size=20):
        np.testing.assert_allclose(tab.scale_radius(t), param.scale_radius(t), rtol=2e-6)
        np.testing.assert_allclose(tab.potential(pos, t), param.potential(pos, t), rtol=2e-6)
        np.testing.assert_allclose(
            tab.acceleration(pos, t), param.acceleration(pos, t), rtol=5e-6, atol=1e-12
        )
        np.testing.assert_allclose(tab.timescale(t), param.timescale(t), rtol=2e-3)


def test_tabulated_interpolates_linearly_and_clamps():
    tab = TabulatedPlummer([0.0, 1.0, 3.0], [100.0, 300.0, 100.0], [1.0, 2.0, 4.0])
    assert tab.mass(0.5) == pytest.approx(200.0)
    assert tab.scale_radius(2.0) == pytest.approx(3.0)
    assert tab.mass(-1.0) == 100.0 and tab.mass(10.0) == 100.0
    assert tab.scale_radius(10.0) == 4.0
    assert tab.mass_rate(0.5) == pytest.approx(200.0)
    assert tab.mass_rate(1.0) == pytest.approx(-100.0)  # right-hand segment at a node
    assert tab.mass_rate(3.5) == 0.0 and tab.radius_rate(-0.5) == 0.0
    assert np.isinf(tab.timescale(5.0))
    single = TabulatedPlummer([0.0], [50.0], [1.0])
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
        (lambda: from_gas_table({"t": [0.0], "M_pl": [1.0]}), "R_pl"),
        (lambda: background_from_dict({"model": "nope"}), "model"),
        (lambda: background_from_dict({"model": "static", "M0": 1.0}), "R_pl0"),
        (
            lambda: background_from_dict(
                {"model": "static", "M0": 1.0, "R_pl0": 1.0, "t_exp": 1.0}
            ),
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


def test_tabulated_from_a_gas_table_file(tmp_path):
    """background_from_dict reads gas_table.ecsv through dcaf_extract.tables."""
    tables = pytest.importorskip("dcaf_extract.tables")
    from astropy import units as u
    from astropy.table import Table

    t = np.array([0.0, 0.5, 1.0, 2.0])
    table = Table({"t": t * u.Myr, "M_pl": (1000.0 + 10 * t) * u.Msun, "R_pl": (1.0 + t) * u.pc})
    table.write(tmp_path / "gas_table.ecsv", format="ascii.ecsv")
    assert set(tables.read_gas_table(tmp_path / "gas_table.ecsv")) >= {"t", "M_pl", "R_pl"}
    bg = background_from_dict({"model": "tabulated", "table": str(tmp_path / "gas_table.ecsv")})
    assert isinstance(bg, TabulatedPlummer)
    assert bg.scale_radius(1.5) == pytest.approx(2.5)
    assert bg.mass(0.25) == pytest.approx(1002.5)
    assert background_from_dict(bg.to_dict()) == bg
