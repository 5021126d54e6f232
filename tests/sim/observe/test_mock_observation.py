"""The mock observation and the observer's diagnostics, on clusters whose answer is known."""

import math

import numpy as np
import pytest

from dcaf_extract.models import plummer, sampling
from dcaf_sim.observe import mock_observation as mo
from dcaf_sim.observe import photometry as gaia_photometry

H = 1.0  # km/s/pc: homologous expansion rate of the test clusters


def _cluster(seed, n=1500, a=0.5, sigma=1.0, rate=H):
    """Plummer positions, v = rate * x + isotropic Gaussian; Kroupa masses; toy photometry."""
    rng = np.random.default_rng(seed)
    pos = plummer.sample_positions(n, a, rng)
    vel = rate * pos + rng.normal(size=(n, 3)) * sigma
    mass = sampling.sample_kroupa_masses(n, rng)
    teff = gaia_photometry.T_EFF_SUN * mass**0.5
    g_abs = gaia_photometry.absolute_g(mass**3.5, teff)
    logg = gaia_photometry.surface_gravity(mass, mass**0.8)
    return pos, vel, mass, g_abs, teff, logg


_COMPARED = (
    "v_out",
    "sigma_out",
    "vout_over_sigma",
    "kappa",
    "kappa_Rh",
    "R_hn",
    "R_hl",
    "t_kin",
    "sigma_los",
)


def _pairs(obs, truth):
    for key in truth:
        if key.split("_2d_true")[0] in _COMPARED:
            yield key, obs[key.replace("_2d_true", "_obs")], truth[key]


@pytest.mark.parametrize(("distance", "rtol"), [(400.0, 5e-3), (1e5, 3e-5)])
def test_perfect_observation_equals_projected_truth(distance, rtol):
    pos, vel, mass, g_abs, _, _ = _cluster(1)
    for los in (2, 0):
        setup = mo.ObservationSetup.perfect(distance_pc=distance, los_axis=los)
        cat = mo.observe(pos, vel, g_abs, setup=setup)
        assert len(cat) == len(pos) and cat.has_rv.all()
        obs = mo.observed_diagnostics(cat)
        truth = mo.projected_truth(pos, vel, los=los, light=10 ** (-0.4 * g_abs), mass=mass)
        pairs = list(_pairs(obs, truth))
        assert len(pairs) == len(_COMPARED)
        for key, o, t in pairs:
            # what is left is perspective: the cluster's depth over its distance
            assert o == pytest.approx(t, rel=rtol), key
        assert obs["distance_obs_pc"] == pytest.approx(distance, rel=1e-4)


def test_perspective_of_a_moving_cluster_is_corrected():
    pos, vel, _, g_abs, _, _ = _cluster(2)
    truth = mo.projected_truth(pos, vel)["kappa_2d_true_kms_pc"]
    # receding at 30 km/s: uncorrected, the cluster would seem to contract by
    # 30 km/s / 400 pc = 0.075 km/s/pc (7.5% of the expansion rate)
    setup = mo.ObservationSetup.perfect(bulk_velocity_kms=(5.0, -3.0, 30.0))
    obs = mo.observed_diagnostics(mo.observe(pos, vel, g_abs, setup=setup))
    assert obs["kappa_obs_kms_pc"] == pytest.approx(truth, rel=5e-3)


def test_homologous_expansion_recovered_within_predicted_errors():
    pulls, sigma_ratio, r_hn = [], [], []
    for seed in range(40):
        pos, vel, _, g_abs, teff, logg = _cluster(seed)
        setup = mo.ObservationSetup(distance_pc=1000.0, seed=seed)
        cat = mo.observe(pos, vel, g_abs, setup=setup, teff=teff, logg=logg)
        obs = mo.observed_diagnostics(cat)
        assert 300 < obs["n_observed"] < 1500  # the G limit cuts the M dwarfs
        pulls.append((obs["kappa_obs_kms_pc"] - H) / obs["kappa_obs_err_kms_pc"])
        truth = mo.projected_truth(pos, vel)
        sigma_ratio.append(obs["sigma_out_obs_kms"] / truth["sigma_out_2d_true_kms"])
        r_hn.append(obs["R_hn_obs_pc"])
    pulls = np.array(pulls)
    assert np.abs(pulls).max() < 4.0
    assert abs(pulls.mean()) < 0.4
    assert 0.75 < pulls.std() < 1.3
    # measurement errors (0.3-3 km/s at 1 kpc) are taken out of the dispersion
    assert np.mean(sigma_ratio) == pytest.approx(1.0, abs=0.05)
    # a Plummer sphere's projected half-number radius is its scale radius
    assert np.mean(r_hn) == pytest.approx(0.5, rel=0.03)
    assert obs["t_kin_gradient_obs_myr"] == pytest.approx(0.9778 / H, rel=0.3)


def test_error_free_values_and_geometry():
    d = 1000.0
    pos = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    vel = np.array([[mo.KMS_PER_MASYR_KPC, 0.0, 0.0], [0.0, 0.0, 10.0], [0.0, 0.0, 0.0]])
    setup = mo.ObservationSetup.perfect(distance_pc=d, ra_deg=0.0, dec_deg=0.0)
    cat = mo.observe(pos, vel, np.zeros(3), setup=setup)
    # x is east (ra grows), y north (dec grows), z away from the observer
    assert cat.ra_deg[0] == pytest.approx(math.degrees(math.atan(1.0 / d)), rel=1e-9)
    assert cat.dec_deg[2] == pytest.approx(math.degrees(math.atan(1.0 / d)), rel=1e-9)
    assert cat.parallax_mas[1] == pytest.approx(1.0, rel=1e-12)
    assert cat.parallax_mas[0] == pytest.approx(1000.0 / math.hypot(d, 1.0), rel=1e-12)
    assert cat.pmra_masyr[0] == pytest.approx(1.0 * d / math.hypot(d, 1.0) ** 1, rel=1e-6)
    assert cat.radial_velocity_kms[1] == pytest.approx(10.0, rel=1e-12)
    assert cat.g_mag[1] == pytest.approx(10.0, abs=1e-12)  # M_G = 0 at 1 kpc


def test_selection_g_limits_crowding_and_rv():
    pos, vel, _, g_abs, teff, logg = _cluster(3, n=400)
    setup = mo.ObservationSetup(g_limit=18.0, crowding_arcsec=0.0)
    cat = mo.observe(pos, vel, g_abs, setup=setup, teff=teff, logg=logg)
    assert cat.g_mag.max() <= 18.0 and cat.g_mag.min() >= 3.0
    # Gaia DR3 radial velocities stop at G_RVS = 14 (about G = 14.7 for a G star)
    assert cat.g_mag[cat.has_rv].max() < 15.5 and cat.has_rv.sum() > 10
    spectro = mo.ObservationSetup(g_limit=18.0, rv_error_kms=0.5, rv_g_limit=16.0)
    cat2 = mo.observe(pos, vel, g_abs, setup=spectro)
    assert np.all(cat2.has_rv == (cat2.g_mag <= 16.0))
    assert np.all(cat2.radial_velocity_error_kms[cat2.has_rv] == 0.5)
    # a pair 0.5 arcsec apart at 400 pc: the fainter one is lost to crowding
    sep = 400.0 * math.radians(0.5 / 3600.0)
    pair = np.array([[0.0, 0.0, 0.0], [sep, 0.0, 0.0], [0.3, 0.3, 0.0]])
    g_pair = np.array([5.0, 6.0, 6.0])
    for crowd, kept in ((1.0, [0, 2]), (0.4, [0, 1, 2]), (0.0, [0, 1, 2])):
        s = mo.ObservationSetup(crowding_arcsec=crowd, rv_error_kms=1.0)
        assert list(mo.observe(pair, np.zeros((3, 3)), g_pair, setup=s).index) == kept
    # dark stars are never seen, even without selection
    g_dark = g_pair.copy()
    g_dark[2] = np.nan
    perfect = mo.ObservationSetup.perfect()
    assert list(mo.observe(pair, np.zeros((3, 3)), g_dark, setup=perfect).index) == [0, 1]


def test_seeded_and_reproducible():
    pos, vel, _, g_abs, teff, logg = _cluster(4, n=300)
    kw = dict(teff=teff, logg=logg)
    a = mo.observe(pos, vel, g_abs, setup=mo.ObservationSetup(seed=5), **kw)
    b = mo.observe(pos, vel, g_abs, setup=mo.ObservationSetup(seed=5), **kw)
    c = mo.observe(pos, vel, g_abs, setup=mo.ObservationSetup(seed=6), **kw)
    np.testing.assert_array_equal(a.pmra_masyr, b.pmra_masyr)
    assert not np.array_equal(a.pmra_masyr, c.pmra_masyr)
    # a stricter G limit keeps the other stars' measured values
    d = mo.observe(pos, vel, g_abs, setup=mo.ObservationSetup(seed=5, g_limit=17.0), **kw)
    keep = np.isin(a.index, d.index)
    np.testing.assert_array_equal(a.pmra_masyr[keep], d.pmra_masyr)


def test_bad_parameters_and_input():
    for kwargs, match in (
        ({"distance_pc": 0.0}, "distance_pc"),
        ({"distance_pc": float("nan")}, "distance_pc"),
        ({"dec_deg": 95.0}, "dec_deg"),
        ({"los_axis": 3}, "los_axis"),
        ({"extinction_g": -1.0}, "extinction_g"),
        ({"g_limit": 2.0}, "g_bright"),
        ({"crowding_arcsec": -1.0}, "crowding_arcsec"),
        ({"rv_error_kms": -0.1}, "rv_error_kms"),
        ({"release": "dr9"}, "release"),
        ({"bulk_velocity_kms": (1.0, 2.0)}, "bulk_velocity_kms"),
        ({"seed": 1.5}, "seed"),
    ):
        with pytest.raises(ValueError, match=match):
            mo.ObservationSetup(**kwargs)
    pos = np.zeros((3, 3))
    with pytest.raises(ValueError, match="teff and logg"):
        mo.observe(pos, pos, np.zeros(3), setup=mo.ObservationSetup())
    with pytest.raises(ValueError, match="finite"):
        mo.observe(np.full((3, 3), np.nan), pos, np.zeros(3))
    with pytest.raises(ValueError, match="g_abs"):
        mo.observe(pos, pos, np.zeros(2))
    # too few stars: NaN diagnostics, not an error
    cat = mo.observe(pos, pos, np.zeros(3), setup=mo.ObservationSetup.perfect())
    obs = mo.observed_diagnostics(cat)
    assert obs["n_observed"] == 3 and math.isnan(obs["kappa_obs_kms_pc"])
