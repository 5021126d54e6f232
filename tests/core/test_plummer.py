"""The Plummer sphere functions against their closed forms."""

import numpy as np
import pytest
from scipy import integrate

from dcaf_extract.constants import G_PC_KMS2_PER_MSUN as G
from dcaf_extract.models import plummer


def test_density_integrates_to_enclosed_mass():
    mass, a = 1.0e4, 2.5
    for r in (0.3, 2.5, 11.0):
        shell, _ = integrate.quad(lambda s: 4 * np.pi * s**2 * plummer.density(s, mass, a), 0, r)
        assert shell == pytest.approx(plummer.enclosed_mass(r, mass, a), rel=1e-10)


def test_half_mass_radius_and_lagrangian_radius_invert_enclosed_fraction():
    a = 3.0
    assert plummer.lagrangian_radius(0.5, a) == pytest.approx(1.30477 * a, rel=1e-5)
    f = np.array([0.05, 0.1, 0.5, 0.9])
    r = plummer.lagrangian_radius(f, a)
    np.testing.assert_allclose(plummer.enclosed_fraction(r, a), f, rtol=1e-12)
    with pytest.raises(ValueError, match="mass fraction"):
        plummer.lagrangian_radius(1.0, a)


def test_gravity_is_minus_gradient_of_potential():
    mass, a = 5.0e3, 1.7
    x = np.array([[0.4, -1.1, 2.0], [3.0, 0.2, -0.5]])
    h = 1e-5
    for axis in range(3):
        dx = np.zeros(3)
        dx[axis] = h
        r_plus = np.linalg.norm(x + dx, axis=1)
        r_minus = np.linalg.norm(x - dx, axis=1)
        grad = (plummer.potential(r_plus, mass, a) - plummer.potential(r_minus, mass, a)) / (2 * h)
        np.testing.assert_allclose(plummer.gravity(x, mass, a)[:, axis], -grad, rtol=1e-6)
    assert plummer.potential(0.0, mass, a) == pytest.approx(-G * mass / a)


def test_sampled_positions_follow_the_enclosed_mass_profile(rng):
    a = 2.0
    pos = plummer.sample_positions(20000, a, rng)
    r = np.linalg.norm(pos, axis=1)
    for f in (0.1, 0.5, 0.9):
        assert np.quantile(r, f / 0.999) == pytest.approx(
            plummer.lagrangian_radius(f, a), rel=0.03
        )
    # isotropy: the mean direction vanishes to sampling precision
    np.testing.assert_allclose(np.mean(pos / r[:, None], axis=0), 0.0, atol=0.03)


def test_jeans_dispersion_satisfies_the_virial_theorem():
    mass, a = 1.0e3, 1.0
    # 2T + W = 0 with T = (3/2) int rho sigma^2 dV and W = -3 pi G M^2 / (32 a)
    t_kin, _ = integrate.quad(
        lambda r: (
            1.5
            * 4
            * np.pi
            * r**2
            * plummer.density(r, mass, a)
            * plummer.velocity_dispersion_1d(r, mass, a) ** 2
        ),
        0,
        np.inf,
    )
    assert 2 * t_kin == pytest.approx(3 * np.pi * G * mass**2 / (32 * a), rel=1e-8)


def test_functions_stay_finite_for_a_dispersed_cloud():
    """An expanding cloud's R_pl passes 1e154 pc (t_exp = 0.05 Myr, 18 Myr later)."""
    import warnings

    x = np.array([[1.0, 2.0, 2.0]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no overflow warnings either
        for a in (1e160, 1e300, np.inf):
            assert plummer.potential(3.0, 1e4, a) == pytest.approx(0.0, abs=1e-150)
            np.testing.assert_allclose(plummer.gravity(x, 1e4, a), 0.0, atol=1e-300)
            assert plummer.enclosed_fraction(3.0, a) == pytest.approx(0.0, abs=1e-300)
            assert plummer.density(3.0, 1e4, a) == pytest.approx(0.0, abs=1e-300)
