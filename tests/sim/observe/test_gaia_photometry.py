"""G magnitudes from luminosity and temperature against published solar and stellar values."""

import numpy as np
import pytest

from dcaf_sim.observe import photometry as gp


def test_sun():
    # Andrae et al. (2018): BC_G(Sun) = +0.06, so M_G(Sun) = 4.74 - 0.06 = 4.68;
    # Casagrande & VandenBerg (2018) give M_G(Sun) = 4.67 from solar spectra.
    assert gp.bolometric_correction_g(5772.0) == pytest.approx(0.06, abs=1e-12)
    assert gp.absolute_g(1.0, 5772.0) == pytest.approx(4.67, abs=0.02)
    assert gp.surface_gravity(1.0, 1.0) == pytest.approx(4.438, abs=1e-3)


def test_branches_join_and_hot_stars():
    lo, hi = gp.BC_G_TEFF_RANGE
    # the two Andrae et al. polynomials meet at 4000 K within their 0.01 mag level
    a, b = gp.bolometric_correction_g([3999.999, 4000.0])
    assert abs(a - b) < 0.01
    # the hot branch joins the Andrae fit continuously at 8000 K
    below, above = gp.bolometric_correction_g([hi - 1e-6, hi + 1e-6])
    assert above == pytest.approx(below, abs=1e-6)
    # Torres (2010) / Flower (1996): BC_V of about -3.0 at 30 000 K (an early B star)
    # and about -0.25 at 10 000 K; G - V is a few hundredths for blue stars
    bc10, bc30 = gp.bolometric_correction_g([10000.0, 30000.0])
    assert bc10 == pytest.approx(-0.25, abs=0.1)
    assert bc30 == pytest.approx(-2.9, abs=0.2)
    # cooler than the fit: its 3300 K value, not an extrapolated quartic
    assert gp.bolometric_correction_g(2500.0) == pytest.approx(gp.bolometric_correction_g(lo))
    assert np.isnan(gp.bolometric_correction_g([np.nan, -1.0])).all()
    assert np.isnan(gp.absolute_g([0.0, np.nan], [5000.0, 5000.0])).all()


def test_g_minus_grvs():
    # Sartoretti et al. (2023): G - G_RVS is about 0.68 for the Sun, ~0 for A0 stars
    # and grows to ~1.3 at 4000 K
    sun, a0, k7 = gp.g_minus_grvs([5772.0, 9700.0, 4000.0])
    assert sun == pytest.approx(0.68, abs=0.05)
    assert a0 == pytest.approx(0.0, abs=0.05)
    assert 1.1 < k7 < 1.4
    assert np.isnan(gp.g_minus_grvs([2000.0, 30000.0, np.nan])).all()
