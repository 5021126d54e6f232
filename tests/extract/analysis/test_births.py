"""Birth records and the birth phase-space fits against sampled inputs."""

import numpy as np
import pytest

from dcaf_extract.constants import G_PC_KMS2_PER_MSUN
from dcaf_extract.fits.births import (
    R_PL0_OVER_R_CL,
    BirthCollector,
    birth_parameters,
    fit_dispersion_profile,
    fit_plummer_radius,
    free_fall_time,
)
from dcaf_extract.models import plummer, sampling


def _births(rng, n, a, sigma0, kappa):
    pos = sampling.sample_birth_positions(n, a, rng)
    vel = sampling.sample_birth_velocities(pos, sigma0, a, kappa, rng)
    return pos, vel


def test_plummer_radius_likelihood(rng):
    pos, _ = _births(rng, 5000, 0.7, 1.0, 1.8)
    a = fit_plummer_radius(np.linalg.norm(pos, axis=1))
    assert a == pytest.approx(0.7, rel=0.03)  # ML error ~ 1/sqrt(N) ~ 1.5%


@pytest.mark.parametrize("kappa", [1.0, 1.8, 2.6])
def test_dispersion_profile_methods(rng, kappa):
    pos, vel = _births(rng, 4000, 0.7, 2.0, kappa)
    r = np.linalg.norm(pos, axis=1)
    s_ml, k_ml = fit_dispersion_profile(r, vel, 0.7)
    s_bin, k_bin = fit_dispersion_profile(r, vel, 0.7, method="binned")
    assert s_ml == pytest.approx(2.0, rel=0.03)
    assert k_ml == pytest.approx(kappa, abs=0.08)
    # both estimators: rms errors ~0.9% (sigma0) and ~0.02 (kappa) at this N
    assert s_bin == pytest.approx(2.0, rel=0.03)
    assert k_bin == pytest.approx(kappa, abs=0.08)


def test_dispersion_method_is_checked(rng):
    with pytest.raises(ValueError, match="method"):
        fit_dispersion_profile(np.ones(5), np.ones((5, 3)), 1.0, method="nope")


def test_collector_keeps_first_appearance():
    c = BirthCollector()
    pos = np.arange(6.0).reshape(2, 3)
    c.add(1.0, [5, 7], pos, -pos, np.array([1.0, 2.0]), np.array([0.9, np.nan]))
    c.add(2.0, [7, 9, 5], pos[[0, 1, 1]] + 100, pos[[0, 1, 1]], np.array([3.0, 4.0, 1.5]))
    rec = c.records()
    assert rec.id.tolist() == [5, 7, 9]
    np.testing.assert_array_equal(rec.position, np.vstack([pos, pos[1] + 100]))
    np.testing.assert_array_equal(rec.t_birth, [0.9, 1.0, 2.0])
    np.testing.assert_array_equal(rec.t_first, [1.0, 1.0, 2.0])
    np.testing.assert_array_equal(rec.mass, [1.5, 3.0, 4.0])  # last mass seen
    with pytest.raises(ValueError, match="time order"):
        c.add(0.5, [], np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0))


def test_free_fall_time_inverts_grid_convention():
    m_cl, t_ff = 6667.0, 1.0
    from dcaf_extract.constants import MYR_PER_PC_PER_KMS

    t_kms = t_ff / MYR_PER_PC_PER_KMS
    r_cl = (8 * G_PC_KMS2_PER_MSUN * m_cl * t_kms**2 / np.pi**2) ** (1 / 3)
    assert R_PL0_OVER_R_CL == pytest.approx(0.6083, abs=1e-4)
    assert free_fall_time(R_PL0_OVER_R_CL * r_cl, m_cl) == pytest.approx(t_ff, rel=1e-12)


def test_birth_parameters(rng):
    r_pl0, m0 = 1.2, 5000.0
    a, sigma0 = 0.5 * r_pl0, 0.3 * np.sqrt(G_PC_KMS2_PER_MSUN * m0 / r_pl0)
    pos, vel = _births(rng, 3000, a, sigma0, 1.8)
    c = BirthCollector()
    masses = sampling.sample_kroupa_masses(3000, rng)
    c.add(0.0, np.arange(3000), pos, vel, masses)
    p = birth_parameters(c.records(), r_pl0=r_pl0, m0=m0, gas_mass_region_t0=4000.0)
    assert p["eta_r"] == pytest.approx(0.5, rel=0.05)
    assert p["eta_sigma"] == pytest.approx(0.3, rel=0.05)
    assert p["kappa_sigma"] == pytest.approx(1.8, abs=0.15)
    assert p["M_star"] == np.sum(masses) and p["N_star"] == 3000
    assert p["SFE"] == pytest.approx(np.sum(masses) / 5000.0, rel=1e-12)  # M_* / M0
    assert p["SFE_region"] == pytest.approx(np.sum(masses) / 4000.0, rel=1e-12)
    assert plummer.HALF_MASS_OVER_SCALE > 1  # sanity on the import used by t_ff


def test_stars_without_a_dispersion_are_one_error_not_a_warning():
    # all stars moving together (or a velocity dataset of zeros): no dispersion to fit;
    # before, log(0) gave a bare RuntimeWarning and a meaningless sigma0 = 0
    r = np.linspace(0.1, 3.0, 20)
    v = np.tile([1.0, -2.0, 0.5], (20, 1))
    for method in ("likelihood", "binned"):
        with pytest.raises(ValueError, match="all 20 stars have zero velocity about their mean"):
            fit_dispersion_profile(r, v, 1.0, method=method, stars_per_bin=5)
    with pytest.raises(ValueError, match="all 20 stars have zero velocity \\(check"):
        fit_dispersion_profile(r, 0 * v, 1.0, subtract_mean=False)
    sigma0, _ = fit_dispersion_profile(r, v + np.eye(3)[np.arange(20) % 3], 1.0)
    assert sigma0 > 0
