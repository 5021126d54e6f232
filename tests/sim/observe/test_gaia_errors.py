"""The Gaia error model against its published values."""

import numpy as np
import pytest

from dcaf_sim.observe import mock_observation as mo


def test_dr3_parallax_formula():
    # Gaia science performance (EDR3/DR3): sigma_plx = sqrt(40 + 800 z + 30 z^2) uas,
    # z = 10^(0.4 (max(G, 13) - 15)): 29.5 uas at G = 15, 12.9 uas on the bright floor
    err = mo.gaia_astrometric_errors([10.0, 15.0, 20.0], release="dr3")
    np.testing.assert_allclose(err["parallax"] * 1000, [12.93, 29.50, 616.4], rtol=2e-3)
    dr4 = mo.gaia_astrometric_errors([15.0], release="dr4")
    assert dr4["parallax"][0] < 0.8 * err["parallax"][1]  # the longer mission does better


@pytest.mark.parametrize(
    ("g", "parallax_mas", "pm_masyr"),
    # Gaia Collaboration, Brown et al. (2021) and Lindegren et al. (2021): typical
    # (median) EDR3/DR3 uncertainties of five-parameter solutions
    [(15.0, 0.025, 0.025), (17.0, 0.07, 0.07), (20.0, 0.5, 0.5), (21.0, 1.3, 1.4)],
)
def test_dr3_astrometry_matches_catalogue_medians(g, parallax_mas, pm_masyr):
    err = mo.gaia_astrometric_errors([g], release="dr3")
    # the performance model is a sky-averaged fit: within 25% of the medians
    assert err["parallax"][0] == pytest.approx(parallax_mas, rel=0.25)
    pm = np.sqrt(err["pmra"][0] * err["pmdec"][0])
    assert pm == pytest.approx(pm_masyr, rel=0.25)


def test_dr3_radial_velocity_precision():
    # Katz et al. (2023): median formal precision 1.3 km/s at G_RVS = 12 and
    # 6.4 km/s at G_RVS = 14 (solar-type dwarfs dominate the sample)
    sig = mo.gaia_rv_errors([12.0, 14.0, 14.5], [5772.0] * 3, [4.44] * 3, release="dr3")
    assert sig[0] == pytest.approx(1.3, rel=0.15)
    assert sig[1] == pytest.approx(6.4, rel=0.15)
    assert np.isnan(sig[2])  # no DR3 radial velocities fainter than G_RVS = 14
    hot = mo.gaia_rv_errors([10.0], [30000.0], [4.0], release="dr3")
    assert np.isnan(hot[0])  # nor for stars hotter than 14 500 K
