"""dcaf_sim.formation: schedulers recover their parameters (docs/method.md section 2.2)."""

import itertools

import numpy as np
import pytest

from dcaf_extract.constants import G_PC_KMS2_PER_MSUN as G
from dcaf_extract.models.plummer import HALF_MASS_OVER_SCALE
from dcaf_sim.formation import BirthPlan, gradual, gradual_from_births, virial, virial_ratio
from dcaf_sim.gas.background import StaticPlummer

GAS = {"gas_mass0": 5000.0, "gas_scale_radius0": 1.2}
PHASE = {"eta_r": 0.5, "eta_sigma": 0.3, "kappa_sigma": 1.8, **GAS}


def _same(a, b):
    return all(
        np.array_equal(getattr(a, k), getattr(b, k))
        for k in ("id", "t_birth", "mass", "position", "velocity")
    )


def test_kroupa_total_mass_within_one_star_of_target():
    plan = gradual(mass_total=1000.0, t_end=2.0, rng=1, **PHASE)
    # masses stay in draw order: the last one is the star that reached the target
    assert plan.total_mass >= 1000.0
    assert plan.total_mass - plan.mass[-1] < 1000.0
    assert plan.mass.min() >= 0.08 and plan.mass.max() <= 150.0
    assert 1000.0 / 1.0 < len(plan) < 1000.0 / 0.3  # Kroupa mean mass ~0.6 Msun


def test_birth_times_uniform_between_start_and_end():
    plan = gradual(n_stars=20000, imf="equal", t_start=0.5, t_end=2.5, rng=2, **PHASE)
    assert np.all(np.diff(plan.t_birth) >= 0)
    assert plan.t_birth.min() >= 0.5 and plan.t_birth.max() <= 2.5
    # uniform: mean 1.5, variance (2^2)/12
    assert plan.t_birth.mean() == pytest.approx(1.5, abs=0.02)
    assert plan.t_birth.var() == pytest.approx(4.0 / 12.0, rel=0.03)
    np.testing.assert_array_equal(plan.id, np.arange(20000))
    np.testing.assert_allclose(plan.mass, 1.0)


def test_positions_half_mass_radius_is_plummer():
    plan = gradual(n_stars=20000, imf="equal", mass_total=1000.0, t_end=1.0, rng=3, **PHASE)
    r = np.linalg.norm(plan.position, axis=1)
    expected = HALF_MASS_OVER_SCALE * PHASE["eta_r"] * GAS["gas_scale_radius0"]
    assert np.median(r) == pytest.approx(expected, rel=0.02)
    assert HALF_MASS_OVER_SCALE == pytest.approx(1.305, abs=1e-3)
    # no bulk motion
    assert np.all(np.abs(plan.velocity.mean(axis=0)) < 0.02)


@pytest.mark.parametrize("kappa_sigma", [1.8, 1.0])
def test_velocity_dispersion_power_law_recovered(kappa_sigma):
    phase = {**PHASE, "kappa_sigma": kappa_sigma}
    plan = gradual(n_stars=40000, imf="equal", t_end=1.0, rng=4, **phase)
    r_star = PHASE["eta_r"] * GAS["gas_scale_radius0"]
    sigma0 = PHASE["eta_sigma"] * np.sqrt(G * GAS["gas_mass0"] / GAS["gas_scale_radius0"])
    r = np.linalg.norm(plan.position, axis=1) / r_star
    edges = np.geomspace(0.2, 4.0, 9)
    centres, sigma = [], []
    for lo, hi in itertools.pairwise(edges):
        sel = (r >= lo) & (r < hi)
        centres.append(np.exp(np.mean(np.log(r[sel]))))
        sigma.append(np.sqrt(np.mean(plan.velocity[sel] ** 2)))  # 1-D: mean over 3 axes
    slope, intercept = np.polyfit(np.log(centres), np.log(sigma), 1)
    assert slope == pytest.approx((2.0 - kappa_sigma) / 2.0, abs=0.02)
    assert np.exp(intercept) == pytest.approx(sigma0, rel=0.02)


@pytest.mark.parametrize("sfe", [1.0, 0.3, 0.05])
def test_virial_start_is_in_equilibrium_with_the_gas(sfe):
    m_star = 1000.0
    m_gas = m_star * (1.0 / sfe - 1.0)
    gas = StaticPlummer(m_gas, 0.8) if m_gas > 0 else None
    ratios = []
    for seed in (11, 12, 13):
        plan = virial(
            n_stars=3000,
            imf="equal",
            mass_total=m_star,
            gas_mass=m_gas,
            gas_scale_radius=0.8,
            rng=seed,
        )
        assert np.all(plan.t_birth == 0.0)
        ratios.append(virial_ratio(plan.mass, plan.position, plan.velocity, gas))
        np.testing.assert_allclose(
            np.average(plan.velocity, axis=0, weights=plan.mass), 0.0, atol=1e-12
        )
    assert np.mean(ratios) == pytest.approx(0.5, abs=0.02)
    # same scale radius as the gas: half-mass radius 1.305 * 0.8
    r = np.linalg.norm(plan.position, axis=1)
    assert np.median(r) == pytest.approx(HALF_MASS_OVER_SCALE * 0.8, rel=0.05)


def test_virial_ratio_sees_the_gas():
    """Stars virialised without the gas are far too cold once the gas is counted."""
    plan = virial(
        n_stars=2000, imf="equal", mass_total=500.0, gas_mass=0.0, gas_scale_radius=1.0, rng=5
    )
    gas = StaticPlummer(1500.0, 1.0)  # SFE 0.25
    q_alone = virial_ratio(plan.mass, plan.position, plan.velocity)
    q_gas = virial_ratio(plan.mass, plan.position, plan.velocity, gas)
    assert q_alone == pytest.approx(0.5, abs=0.03)
    assert q_gas == pytest.approx(0.5 * 0.25, rel=0.08)


@pytest.mark.parametrize(
    "scheduler",
    [
        lambda seed: gradual(mass_total=300.0, t_end=1.0, rng=seed, **PHASE),
        lambda seed: gradual(n_stars=200, imf="kroupa", t_end=1.0, rng=seed, **PHASE),
        lambda seed: virial(mass_total=300.0, gas_mass=900.0, gas_scale_radius=1.0, rng=seed),
        lambda seed: gradual_from_births(
            {"t_birth": np.linspace(0, 1, 50)}, masses="kroupa", rng=seed, **PHASE
        ),
    ],
)
def test_one_seed_fixes_a_realization(scheduler):
    a, b, c = scheduler(7), scheduler(7), scheduler(8)
    assert _same(a, b)
    assert not np.array_equal(a.position[:10], c.position[:10])
    # a Generator works like a seed
    assert _same(scheduler(np.random.default_rng(7)), a)


def test_given_birth_times_are_kept():
    t = np.array([0.3, 0.1, 0.7, 0.2])
    m = np.array([1.0, 2.0, 3.0, 4.0])
    plan = gradual(t_birth=t, masses=m, rng=1, **PHASE)
    np.testing.assert_array_equal(plan.t_birth, np.sort(t))
    np.testing.assert_array_equal(plan.mass, [2.0, 4.0, 1.0, 3.0])  # follow their times
    drawn = gradual(t_birth=t, imf="kroupa", rng=1, **PHASE)
    np.testing.assert_array_equal(drawn.t_birth, np.sort(t))
    assert len(drawn) == 4
    equal = gradual(t_birth=t, imf="equal", mass_total=10.0, rng=1, **PHASE)
    np.testing.assert_allclose(equal.mass, 2.5)


def test_births_table_times_masses_and_phase_space():
    rng = np.random.default_rng(0)
    n = 30
    births = {
        "id": np.arange(100, 100 + n),
        "t_birth": rng.uniform(0, 2, n),
        "mass": rng.uniform(0.1, 5, n),
        **{k: rng.normal(size=n) for k in ("x", "y", "z", "vx", "vy", "vz")},
    }
    order = np.argsort(births["t_birth"])
    plan = gradual_from_births(births, phase_space="table", rng=1)
    np.testing.assert_array_equal(plan.t_birth, births["t_birth"][order])
    np.testing.assert_array_equal(plan.mass, births["mass"][order])
    np.testing.assert_array_equal(plan.id, births["id"][order])
    np.testing.assert_array_equal(plan.position[:, 1], births["y"][order])
    np.testing.assert_array_equal(plan.velocity[:, 2], births["vz"][order])

    sampled = gradual_from_births(births, rng=1, **PHASE)
    np.testing.assert_array_equal(sampled.mass, births["mass"][order])
    assert not np.array_equal(sampled.position, plan.position)
    eq = gradual_from_births(births, masses="equal", phase_space="table", rng=1)
    np.testing.assert_allclose(eq.total_mass, births["mass"].sum(), rtol=1e-12)
    with pytest.raises(ValueError, match="eta_r"):
        gradual_from_births(births, rng=1)
    with pytest.raises(ValueError, match="vx"):
        gradual_from_births({"t_birth": [0.0], "mass": [1.0]}, phase_space="table", rng=1)


def test_born_in_windows_partition_the_plan():
    plan = gradual(n_stars=500, imf="equal", t_end=1.0, rng=9, **PHASE)
    edges = np.linspace(0.0, 1.0, 17)
    counts = [len(plan.subset(plan.born_in(a, b))) for a, b in itertools.pairwise(edges)]
    counts[-1] += int(np.sum(plan.t_birth == 1.0))
    assert sum(counts) == 500
    s = plan.born_in(0.25, 0.5)
    assert np.all((plan.t_birth[s] >= 0.25) & (plan.t_birth[s] < 0.5))
    again = BirthPlan.from_dict(plan.to_dict())
    assert _same(again, plan)
    zero = virial(n_stars=5, imf="equal", gas_mass=0.0, gas_scale_radius=1.0, rng=1)
    assert len(zero.subset(zero.born_in(0.0, 1 / 128))) == 5


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: gradual(mass_total=100.0, t_end=1.0, rng=1, **{**PHASE, "eta_r": -1.0}), "eta_r"),
        (
            lambda: gradual(mass_total=100.0, t_end=1.0, rng=1, **{**PHASE, "gas_mass0": -5.0}),
            "gas_mass0",
        ),
        (lambda: gradual(mass_total=-1.0, t_end=1.0, rng=1, **PHASE), "mass_total"),
        (lambda: gradual(n_stars=0, imf="equal", t_end=1.0, rng=1, **PHASE), "n_stars"),
        (lambda: gradual(mass_total=10.0, n_stars=5, t_end=1.0, rng=1, **PHASE), "exactly one"),
        (lambda: gradual(mass_total=10.0, imf="salpeter", t_end=1.0, rng=1, **PHASE), "imf"),
        (lambda: gradual(mass_total=10.0, t_start=2.0, t_end=1.0, rng=1, **PHASE), "t_end"),
        (lambda: gradual(mass_total=10.0, rng=1, **PHASE), "t_end"),
        (lambda: gradual(mass_total=10.0, t_end=1.0, rng=1.5, **PHASE), "rng"),
        (
            lambda: virial(mass_total=10.0, gas_mass=1.0, gas_scale_radius=0.0, rng=1),
            "gas_scale_radius",
        ),
        (
            lambda: BirthPlan([0, 0], [0.0, 1.0], [1.0, 1.0], np.zeros((2, 3)), np.zeros((2, 3))),
            "unique",
        ),
        (
            lambda: BirthPlan([0, 1], [1.0, 0.0], [1.0, 1.0], np.zeros((2, 3)), np.zeros((2, 3))),
            "sorted",
        ),
        (
            lambda: BirthPlan([0, 1], [0.0, 1.0], [1.0, 1.0], np.zeros((2, 2)), np.zeros((2, 3))),
            "position",
        ),
    ],
)
def test_bad_parameters_raise_naming_them(call, match):
    with pytest.raises(ValueError, match=match):
        call()
