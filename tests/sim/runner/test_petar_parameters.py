"""PeTar's parameter rule (docs/method.md section 2.3.1): known answers, and PeTar's own choice."""

import math

import numpy as np
import pytest

from dcaf_extract.constants import G_PC_KMS2_PER_MSUN, MYR_PER_PC_PER_KMS
from dcaf_extract.models import plummer
from dcaf_sim.integrators.petar_parameters import (
    petar_parameters,
    potential_energy,
    velocity_dispersion_1d,
)


def _virial_plummer(n, mass, scale_radius, rng):
    """Equal-mass Plummer stars, isotropic Gaussian velocities of the local Jeans dispersion."""
    x = plummer.sample_positions(n, scale_radius, rng)
    sigma = plummer.velocity_dispersion_1d(np.linalg.norm(x, axis=1), mass, scale_radius)
    v = rng.normal(size=(n, 3)) * sigma[:, None]
    return np.full(n, mass / n), x - x.mean(0), v - v.mean(0)


def test_rule_on_a_virialised_plummer_sphere(rng):
    # virial equilibrium: sigma_3D^2 = G M / (2 R_v), R_v = 16 a / (3 pi), so PeTar's
    # r_out = 0.1 G M / (N^(1/3) sigma_3D^2) = 0.2 R_v / N^(1/3), whatever M and a
    n, mass, a = 20000, 5000.0, 0.8
    m, x, v = _virial_plummer(n, mass, a, rng)
    p = petar_parameters(m, x, v)
    r_v = 16.0 * a / (3.0 * math.pi)
    assert p.r_out == pytest.approx(0.2 * r_v / n ** (1.0 / 3.0), rel=0.02)
    sigma_1d = math.sqrt(G_PC_KMS2_PER_MSUN * mass / (6.0 * r_v))
    assert p.sigma_1d_kms == pytest.approx(sigma_1d, rel=0.02)
    # tree step: 0.1 r_out / sigma rounded down to a power of two (sigma in pc/Myr)
    crossing = 0.1 * p.r_out / (p.sigma_1d_kms / MYR_PER_PC_PER_KMS)
    assert p.dt_soft <= crossing < 2 * p.dt_soft and math.frexp(p.dt_soft)[0] == 0.5
    assert p.r_bin == pytest.approx(0.08 * p.r_out, rel=1e-12)  # 0.8 r_in, r_in = 0.1 r_out
    speed = p.sigma_1d_kms / MYR_PER_PC_PER_KMS
    assert p.r_search_min == pytest.approx(p.r_out + 3.0 * speed * p.dt_soft, rel=1e-12)
    assert (p.n_stars, p.mass_msun) == (n, pytest.approx(mass))
    # the scales enter as PeTar's formula says: 4x the mass at the same velocities
    # (a 4x deeper cluster with the same sigma) gives 4x r_out
    assert petar_parameters(4 * m, x, v).r_out == pytest.approx(4 * p.r_out, rel=1e-12)


def test_fixed_values_and_the_bridge_step_bound(rng):
    m, x, v = _virial_plummer(500, 300.0, 0.5, rng)
    free = petar_parameters(m, x, v)
    bounded = petar_parameters(m, x, v, dt_max=free.dt_soft / 8)
    assert bounded.dt_soft == free.dt_soft / 8 and bounded.r_out == free.r_out
    speed = free.sigma_1d_kms / MYR_PER_PC_PER_KMS
    given_dt = petar_parameters(m, x, v, dt_soft=2.0**-12)  # r_out from the step: 10 sigma dt
    assert given_dt.dt_soft == 2.0**-12
    assert given_dt.r_out == pytest.approx(10.0 * speed * 2.0**-12, rel=1e-12)
    given_r = petar_parameters(m, x, v, r_out=0.05, r_bin=0.002)
    assert (given_r.r_out, given_r.r_bin) == (0.05, 0.002)
    assert given_r.dt_soft <= 0.1 * 0.05 / speed < 2 * given_r.dt_soft
    with pytest.raises(ValueError, match="exceeds the largest allowed"):
        petar_parameters(m, x, v, dt_soft=2.0**-4, dt_max=2.0**-6)
    with pytest.raises(ValueError, match="r_bin must be in"):
        petar_parameters(m, x, v, r_out=0.01, r_bin=0.02)
    with pytest.raises(ValueError, match=">= 2 stars"):
        petar_parameters(m[:1], x[:1], v[:1])


def test_stars_born_at_rest_get_their_virial_dispersion():
    # two stars of 1 Msun 0.1 pc apart: W = -G / 0.1, sigma_3D^2 = |W| / M
    m, x, v = np.ones(2), np.array([[0.0, 0, 0], [0.1, 0, 0]]), np.zeros((2, 3))
    assert potential_energy(m, x) == pytest.approx(-G_PC_KMS2_PER_MSUN / 0.1, rel=1e-12)
    assert velocity_dispersion_1d(m, v) == 0.0
    p = petar_parameters(m, x, v)
    assert p.sigma_1d_kms == 0.0
    assert p.sigma_used_kms == pytest.approx(math.sqrt(G_PC_KMS2_PER_MSUN / 0.1 / 6.0), 1e-12)
    # r_out = 0.1 G M / (N^(1/3) sigma_3D^2) = 0.1 (2 G) / (2^(1/3) 5 G), below 3 x 0.05 pc
    assert p.r_out == pytest.approx(0.04 / 2 ** (1 / 3), rel=1e-9)


@pytest.mark.amuse
@pytest.mark.petar
def test_rule_is_the_one_petar_applies_itself(rng):
    """With no parameters set, PeTar derives them from the stars it is given: the same."""
    from amuse.community.petar.interface import petar
    from amuse.datamodel import Particles
    from amuse.units import nbody_system, units

    from dcaf_sim.amuse_env import worker_channel

    m, x, v = _virial_plummer(300, 200.0, 0.4, rng)
    code = petar(nbody_system.nbody_to_si(200.0 | units.MSun, 1.0 | units.Myr),
                 channel_type=worker_channel())  # fmt: skip
    try:
        stars = Particles(len(m))
        stars.mass = m | units.MSun
        stars.position = x | units.parsec
        stars.velocity = v | units.kms
        code.particles.add_particles(stars)
        code.commit_particles()  # PeTar::initialParameters derives them here
        theirs = {
            key: getattr(code.parameters, key).value_in(units.parsec)
            for key in ("r_out", "r_bin", "r_search_min")
        }
        theirs["dt_soft"] = code.parameters.dt_soft.value_in(units.Myr)
    finally:
        code.stop()
    ours = petar_parameters(m, x, v)
    # AMUSE's G (its solar mass) differs from D-CAF's by 2.5e-4
    for key in ("r_out", "r_bin", "r_search_min"):
        assert getattr(ours, key) == pytest.approx(theirs[key], rel=1e-3), key
    assert ours.dt_soft == pytest.approx(theirs["dt_soft"], rel=1e-9)
