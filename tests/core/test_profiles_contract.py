"""Every gas profile keeps the contract of the profile family (docs/method.md section 2.1.2).

Run over every profile in :data:`dcaf_sim.gas.PROFILES` and over a throw-away profile
(the isochrone, registered from here as "test-isochrone", a name no real profile takes)
that declares only a density, an enclosed mass and a potential, so that the family's
general forms are held to the same numbers as the closed forms: the enclosed mass is the
integrated density, the potential's gradient is G M(<r) / r^2 and it vanishes at
infinity, the Lagrangian radius inverts the enclosed fraction, the half-mass radius and
the scale radius holding a fraction inside a radius are what they say, and the two-phase
law and the grid's Table 2 models realise the F_ret,max and the half-mass radius asked.
"""

import warnings

import numpy as np
import pytest
from scipy.integrate import quad

from dcaf_extract.constants import G_PC_KMS2_PER_MSUN as G
from dcaf_extract.models import profiles as family
from dcaf_sim.config import RunConfig
from dcaf_sim.gas import PROFILES
from dcaf_sim.gas.background import background_from_dict
from dcaf_sim.gas.profiles import RadialProfile
from dcaf_sim.grid.files import run_config
from dcaf_sim.grid.models import cloud_radius, table2_free_fall_time, table2_model

THROW_AWAY = "test-isochrone"
MASS, SCALE = 750.0, 1.7
FRACTIONS = np.array([1e-4, 0.01, 0.1, 0.25, 0.5, 0.75, 0.9, 0.999])


class Isochrone(RadialProfile):
    """Henon's isochrone, Phi = -G M / (b + sqrt(b^2 + r^2)): no closed-form radii."""

    name = THROW_AWAY

    @staticmethod
    def _ratios(r, radius):
        """s = sqrt(b^2 + r^2), b / s and r / s (finite for b up to inf)."""
        x = np.asarray(r, dtype=float) / radius
        u = 1.0 / np.hypot(x, 1.0)
        return radius * np.hypot(x, 1.0), u, x * u

    def density(self, r, mass, radius):
        s, u, v = self._ratios(r, radius)
        shape = (3.0 * (1.0 + u) - v * v * (u + 3.0)) / (1.0 + u) ** 3
        return mass / (4.0 * np.pi) / s / s / s * shape

    def enclosed_mass(self, r, mass, radius):
        _, u, v = self._ratios(r, radius)
        return mass * v**3 / (1.0 + u) ** 2

    def potential(self, r, mass, radius):
        r = np.asarray(r, dtype=float)
        return -G * mass / (radius + np.hypot(r, radius))


@pytest.fixture(params=[*PROFILES.names(), THROW_AWAY])
def name(request):
    if request.param != THROW_AWAY:
        yield request.param
        return
    with PROFILES.registered(THROW_AWAY, Isochrone):
        yield THROW_AWAY


@pytest.fixture
def profile(name):
    return PROFILES[name]()


def test_every_profile_is_a_member_of_the_family(profile, name):
    assert isinstance(profile, family.RadialProfile) and profile.name == name
    assert profile == PROFILES[name]() and hash(profile) == hash(PROFILES[name]())


@pytest.mark.parametrize("r", [0.05, 0.6, 1.7, 4.0, 25.0])
def test_the_enclosed_mass_is_the_integrated_density(profile, r):
    mass, _ = quad(
        lambda s: 4.0 * np.pi * s * s * float(profile.density(s, MASS, SCALE)),
        0.0,
        r,
        epsabs=0.0,
        epsrel=1e-12,
        limit=200,
    )
    assert float(profile.enclosed_mass(r, MASS, SCALE)) == pytest.approx(mass, rel=1e-8)
    assert float(profile.enclosed_fraction(r, SCALE)) * MASS == pytest.approx(
        float(profile.enclosed_mass(r, MASS, SCALE)), rel=1e-14
    )


def test_the_profile_is_homologous(profile):
    r = np.geomspace(1e-3, 1e3, 61)
    np.testing.assert_allclose(
        profile.density(r * SCALE, MASS, SCALE), MASS / SCALE**3 * profile.density(r, 1.0, 1.0),
        rtol=1e-12,
    )  # fmt: skip
    np.testing.assert_allclose(
        profile.enclosed_fraction(r * SCALE, SCALE), profile.enclosed_fraction(r, 1.0), rtol=1e-12
    )


def test_the_potential_is_the_field_of_the_enclosed_mass(profile):
    r = np.geomspace(0.01, 100.0, 41) * SCALE
    h = 1e-4 * r
    phi = profile.potential
    slope = (phi(r + h, MASS, SCALE) - phi(r - h, MASS, SCALE)) / (2 * h)
    np.testing.assert_allclose(slope, G * profile.enclosed_mass(r, MASS, SCALE) / r**2, rtol=1e-6)
    # zero at infinity: -G M / r far outside
    far = 1e9 * SCALE
    assert float(profile.potential(far, MASS, SCALE)) == pytest.approx(-G * MASS / far, rel=1e-6)
    # and the acceleration of the background is its gradient
    pos = np.column_stack([r, np.zeros_like(r), np.zeros_like(r)])
    acc = profile.acceleration(pos, MASS, SCALE)[:, 0]
    np.testing.assert_allclose(acc, -slope, rtol=1e-6)


def test_the_lagrangian_radius_inverts_the_enclosed_fraction(profile):
    r = profile.lagrangian_radius(FRACTIONS, SCALE)
    np.testing.assert_allclose(profile.enclosed_fraction(r, SCALE), FRACTIONS, rtol=1e-10)
    # the closed forms agree with the family's general inverse
    general = family.RadialProfile.lagrangian_radius(profile, FRACTIONS, SCALE)
    np.testing.assert_allclose(r, general, rtol=1e-10)
    assert np.shape(profile.lagrangian_radius(0.3, SCALE)) == ()
    for bad in (0.0, 1.0, -0.1, 1.5, [0.2, 1.0]):
        with pytest.raises(ValueError, match=r"\(0, 1\)"):
            profile.lagrangian_radius(bad, SCALE)


def test_the_half_mass_radius_and_its_inverse(profile):
    r_h = float(profile.half_mass_radius(SCALE))
    assert float(profile.enclosed_fraction(r_h, SCALE)) == pytest.approx(0.5, rel=1e-12)
    general = float(family.RadialProfile.half_mass_radius(profile, SCALE))
    assert r_h == pytest.approx(general, rel=1e-12)
    assert float(profile.radius_for_half_mass(r_h)) == pytest.approx(SCALE, rel=1e-12)
    # the Plummer sphere of the same half-mass radius
    a_eq = float(profile.plummer_equivalent_radius(SCALE))
    assert float(family.PLUMMER.half_mass_radius(a_eq)) == pytest.approx(r_h, rel=1e-12)


def test_the_scale_radius_that_holds_a_fraction_inside_a_radius(profile):
    r = 0.8
    a = profile.scale_radius_enclosing(FRACTIONS, r)
    np.testing.assert_allclose(profile.enclosed_fraction(r, a), FRACTIONS, rtol=1e-10)
    general = family.RadialProfile.scale_radius_enclosing(profile, FRACTIONS, r)
    np.testing.assert_allclose(a, general, rtol=1e-10)
    with pytest.raises(ValueError, match=r"\(0, 1\)"):
        profile.scale_radius_enclosing(1.0, r)


def test_a_dispersed_profile_is_finite_without_warnings(profile):
    r = np.array([0.0, 1e-3, 1.0, 1e3])
    pos = np.column_stack([r, r, r])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for a in (1e200, np.inf):
            for values in (
                profile.density(r[1:], MASS, a),
                profile.enclosed_mass(r, MASS, a),
                profile.potential(r, MASS, a),
                profile.acceleration(pos, MASS, a),
            ):
                assert np.all(np.isfinite(values))
            np.testing.assert_allclose(profile.enclosed_mass(r, MASS, a), 0.0, atol=1e-300)


@pytest.mark.parametrize("f_ret_max", [1.0, 1.5, 2.0, 4.0])
@pytest.mark.parametrize("f_cal", [0.1, 0.2])
def test_the_two_phase_law_realises_the_f_ret_max_asked(name, profile, f_ret_max, f_cal):
    """The retention at the calibration shell at t_ge, from the law's own M(t), R(t)."""
    bg = background_from_dict(
        {
            "law": "parameterized",
            "profile": name,
            "M0": 5000.0,
            "R_pl0": 1.2,
            "t_ge": 1.3,
            "F_ret_max": f_ret_max,
            "t_exp": 0.5,
            "f_cal": f_cal,
        }
    )
    assert bg.law.profile == profile
    m0, r0 = float(bg.mass(0.0)), float(bg.scale_radius(0.0))
    r_cal = profile.lagrangian_radius(f_cal, r0)
    t_ge = bg.law.t_ge
    realised = (
        float(bg.mass(t_ge)) / m0
        * profile.enclosed_fraction(r_cal, bg.scale_radius(t_ge))
        / profile.enclosed_fraction(r_cal, r0)
    )  # fmt: skip
    assert realised == pytest.approx(f_ret_max, rel=1e-9)
    # and the run's record rebuilds the same law for the same profile
    again = background_from_dict(bg.to_dict())
    assert again == bg and float(again.scale_radius(t_ge)) == float(bg.scale_radius(t_ge))


TABLE2 = {
    "M_star": 1000.0,
    "SFE": 0.15,
    "F_ret_max": 2.5,
    "t_ff": 1.0,
    "t_ge_over_tff": 1.0,
    "t_exp_over_tff": 0.5,
    "eta_sigma": 0.3,
    "eta_r": 0.5,
    "kappa_sigma": 1.8,
}


@pytest.mark.parametrize("t_ff", [0.5, 3.0])
def test_a_table2_run_has_the_half_mass_radius_and_f_ret_max_asked(name, profile, t_ff):
    model = table2_model({**TABLE2, "t_ff": t_ff}, profile=name)
    p = model.params
    assert p["R_cl"] == cloud_radius(p["M_cl"], t_ff)
    cfg = run_config(model, 0, seed=1, overrides={"gas": {"profile": name}})
    bg = RunConfig.from_dict(cfg).gas.background
    assert bg.profile == profile
    r0 = float(bg.scale_radius(0.0))
    # the half-mass radius of the uniform sphere of mass M_cl and free-fall time t_ff
    assert float(profile.half_mass_radius(r0)) == pytest.approx(
        0.5 ** (1 / 3) * p["R_cl"], rel=1e-12
    )
    assert table2_free_fall_time(p["M0"], r0, name) == pytest.approx(t_ff, rel=1e-12)
    r_cal = profile.lagrangian_radius(0.1, r0)
    t_ge = bg.law.t_ge
    realised = profile.enclosed_fraction(r_cal, bg.scale_radius(t_ge)) / 0.1
    assert realised == pytest.approx(TABLE2["F_ret_max"], rel=1e-9)


def test_the_built_in_profiles_closed_forms():
    """The numbers the paper's convention and Hernquist (1990) give."""
    plummer, hernquist = PROFILES["plummer"](), PROFILES["hernquist"]()
    assert float(plummer.half_mass_radius(1.0)) == pytest.approx(1.30477, rel=1e-5)
    assert float(hernquist.half_mass_radius(1.0)) == pytest.approx(1.0 + np.sqrt(2.0), rel=1e-15)
    r = np.array([0.3, 1.0, 4.0])
    a = 0.9
    np.testing.assert_allclose(
        hernquist.density(r, MASS, a), MASS * a / (2 * np.pi * r * (r + a) ** 3), rtol=1e-14
    )
    np.testing.assert_allclose(hernquist.enclosed_mass(r, MASS, a), MASS * r**2 / (r + a) ** 2)
    np.testing.assert_allclose(hernquist.potential(r, MASS, a), -G * MASS / (r + a), rtol=1e-15)
    # Table 2: R_pl0 / R_cl = 0.5^(1/3) / (r_h / a)
    model = {n: table2_model(TABLE2, profile=n).params for n in ("plummer", "hernquist")}
    assert model["plummer"]["R_pl0"] / model["plummer"]["R_cl"] == pytest.approx(0.6083, rel=1e-4)
    assert model["hernquist"]["R_pl0"] / model["hernquist"]["R_cl"] == pytest.approx(
        0.5 ** (1 / 3) / (1 + np.sqrt(2)), rel=1e-12
    )
    assert model["hernquist"]["R_pl0"] / model["hernquist"]["R_cl"] == pytest.approx(
        0.3288, abs=1e-4
    )
