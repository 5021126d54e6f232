"""dcaf_sim.run.bridge: the background as an AMUSE Bridge partner that sees the right time.

The fast tests use AMUSE's units and Bridge with an in-memory drifting "code"
(no worker); the @amuse test integrates test stars with ph4 in an expanding
background and compares them with scipy's solve_ivp.
"""

import itertools

import numpy as np
import pytest
from amuse.units import units
from scipy.integrate import solve_ivp

from dcaf_sim.gas.background import ParameterizedPlummer, StaticPlummer
from dcaf_sim.run.bridge import BackgroundPartner, make_bridge

EXPANDING = {"M0": 3000.0, "R_pl0": 1.0, "t_ge": 2.0, "F_ret_max": 2.0, "t_exp": 4.0}
POS0 = np.array([[0.5, 0, 0], [0, 1.0, 0.2], [-0.8, 0.3, -0.4], [0.3, -0.6, 0.9]])


def _myr_per_pc_per_kms():
    """pc / (km/s) in AMUSE's Myr (tropical year; D-CAF's constant uses the Julian one)."""
    return (1.0 | units.parsec / units.kms).value_in(units.Myr)


def _initial_velocities(bg):
    """Mildly eccentric, inclined orbits: 0.9 v_circ tangential plus 0.1 v_circ radial."""
    vel = []
    for x in POS0:
        r = np.linalg.norm(x)
        vc = np.sqrt(np.linalg.norm(bg.acceleration(x, 0.0)) * r)
        e = np.cross(x, [0.2, 0.3, 1.0])
        e /= np.linalg.norm(e)
        vel.append(0.9 * vc * e + 0.1 * vc * x / r)
    return np.array(vel)


def _reference_orbits(bg, pos0, vel0, t_end):
    """solve_ivp (DOP853, rtol 1e-10) in the time-dependent potential, split at kinks."""
    c = _myr_per_pc_per_kms()
    n = len(pos0)

    def rhs(t, y):
        x, v = y[: 3 * n].reshape(n, 3), y[3 * n :].reshape(n, 3)
        return np.concatenate([(v / c).ravel(), (bg.acceleration(x, t) / c).ravel()])

    y = np.concatenate([pos0.ravel(), vel0.ravel()])
    edges = [0.0, *[b for b in bg.breakpoints if 0.0 < b < t_end], t_end]
    for t1, t2 in itertools.pairwise(edges):
        sol = solve_ivp(rhs, (t1, t2), y, method="DOP853", rtol=1e-10, atol=1e-12)
        assert sol.success
        y = sol.y[:, -1]
    return y[: 3 * n].reshape(n, 3)


class DriftingCode:
    """A worker-free stand-in for a gravity code: particles drift in straight lines."""

    def __init__(self, pos, vel):
        from amuse.datamodel import Particles

        self.particles = Particles(len(pos))
        self.particles.mass = 1.0 | units.MSun
        self.particles.position = pos | units.parsec
        self.particles.velocity = vel | units.kms
        self.model_time = 0.0 | units.Myr

    def evolve_model(self, t):
        self.particles.position += self.particles.velocity * (t - self.model_time)
        self.model_time = t


def test_partner_fields_match_background_in_amuse_units(rng):
    bg = ParameterizedPlummer.from_parameters(**EXPANDING)
    partner = BackgroundPartner(bg)
    partner.evolve_model(2.5 | units.Myr)
    pos = rng.normal(size=(7, 3))
    x, y, z = (pos[:, k] | units.parsec for k in range(3))
    eps = np.full(7, 0.01) | units.parsec  # ignored
    ax, ay, az = partner.get_gravity_at_point(eps, x.as_quantity_in(units.m), y, z)
    acc = np.column_stack([a.value_in(units.kms**2 / units.parsec) for a in (ax, ay, az)])
    np.testing.assert_allclose(acc, bg.acceleration(pos, 2.5), rtol=1e-12)
    phi = partner.get_potential_at_point(eps, x, y, z).value_in(units.kms**2)
    np.testing.assert_allclose(phi, bg.potential(pos, 2.5), rtol=1e-12)
    doubled = BackgroundPartner(bg, start_time=2.5, double_potential=True)
    phi2 = doubled.get_potential_at_point(eps, x, y, z).value_in(units.kms**2)
    np.testing.assert_allclose(phi2, 2.0 * bg.potential(pos, 2.5), rtol=1e-12)
    assert partner.time_calls == 1 and partner.time_myr == 2.5
    assert partner.model_time.value_in(units.Myr) == 2.5
    assert not hasattr(partner, "particles")  # Bridge adds it as a plain code


def test_make_bridge_moves_the_partner_clock_and_kicks_at_the_right_time():
    """Bridge + partner reproduces a numpy kick-drift-kick with the kick-time field."""
    bg = ParameterizedPlummer.from_parameters(**EXPANDING)
    vel0 = _initial_velocities(bg)
    code = DriftingCode(POS0, vel0)
    partner = BackgroundPartner(bg)
    dt, n_steps = 1.0 / 16.0, 48
    bridge = make_bridge(code, partner, dt)
    assert partner in bridge.codes
    bridge.evolve_model(n_steps * dt | units.Myr)
    assert partner.model_time.value_in(units.Myr) == pytest.approx(n_steps * dt, rel=1e-14)
    assert partner.time_calls == n_steps
    assert partner.gravity_calls == n_steps + 1

    # the same scheme in numpy: kicks at t_k with the field of t_k
    c = _myr_per_pc_per_kms()
    x, v = POS0.copy(), vel0.copy()
    v += 0.5 * dt * bg.acceleration(x, 0.0) / c
    for k in range(n_steps):
        x += dt * v / c
        v += (0.5 if k == n_steps - 1 else 1.0) * dt * bg.acceleration(x, (k + 1) * dt) / c
    np.testing.assert_allclose(code.particles.position.value_in(units.parsec), x, rtol=1e-11)
    np.testing.assert_allclose(code.particles.velocity.value_in(units.kms), v, rtol=1e-11)


def test_partner_started_late_follows_bridge_offsets():
    """A resumed run: the partner starts at run time 3 while Bridge's clock starts at 0."""
    partner = BackgroundPartner(StaticPlummer(1.0, 1.0), start_time=3.0)
    code = DriftingCode(POS0, np.zeros((4, 3)))
    bridge = make_bridge(code, partner, 0.25 | units.Myr)
    bridge.evolve_model(1.0 | units.Myr)
    assert partner.time_myr == pytest.approx(4.0)


def test_make_bridge_rejects_bad_timestep():
    code = DriftingCode(POS0, np.zeros((4, 3)))
    with pytest.raises(ValueError, match="timestep"):
        make_bridge(code, BackgroundPartner(StaticPlummer(1.0, 1.0)), 0.0)
    with pytest.raises(ValueError, match="background"):
        BackgroundPartner(object())


@pytest.fixture
def ph4_test_stars():
    """A ph4 worker with four 1e-6 Msun test stars; stopped even when the test fails."""
    from amuse.community.ph4 import Ph4
    from amuse.datamodel import Particles
    from amuse.units import nbody_system

    from dcaf_sim.amuse_env import worker_channel

    bg = ParameterizedPlummer.from_parameters(**EXPANDING)
    vel0 = _initial_velocities(bg)
    converter = nbody_system.nbody_to_si(1.0 | units.MSun, 1.0 | units.Myr)
    codes = []

    def start():
        code = Ph4(converter, channel_type=worker_channel())
        codes.append(code)
        p = Particles(len(POS0))
        p.mass = 1e-6 | units.MSun
        p.position = POS0 | units.parsec
        p.velocity = vel0 | units.kms
        code.particles.add_particles(p)
        return code

    try:
        yield bg, vel0, start
    finally:
        for code in codes:
            code.stop()


@pytest.mark.amuse
def test_ph4_test_stars_follow_solve_ivp_in_expanding_background(ph4_test_stars):
    """Validation (e): 8 Myr (several orbits, collapse then expansion by e^1.5)."""
    bg, vel0, start = ph4_test_stars
    t_end, dt = 8.0, 1.0 / 128.0  # KDK error measured: 1.3e-3 at 1/64, 3.2e-4 at 1/128
    ref = _reference_orbits(bg, POS0, vel0, t_end)
    size = np.maximum(np.linalg.norm(ref, axis=1), np.linalg.norm(POS0, axis=1))
    # the gas expands: the orbits grow (a frozen background would keep them in place)
    assert np.all(np.linalg.norm(ref, axis=1) > 1.5 * np.linalg.norm(POS0, axis=1))

    code = start()
    partner = BackgroundPartner(bg)
    bridge = make_bridge(code, partner, dt)
    bridge.evolve_model(t_end | units.Myr)
    pos = code.particles.position.value_in(units.parsec)
    err = np.linalg.norm(pos - ref, axis=1) / size
    assert np.all(err < 1e-3), err
    assert partner.model_time.value_in(units.Myr) == pytest.approx(t_end, rel=1e-14)
    assert partner.time_calls == int(t_end / dt)

    # the same run with the partner NOT added as a system: frozen background, far off
    frozen_code = start()
    frozen = BackgroundPartner(bg)
    from amuse.couple.bridge import Bridge

    wrong = Bridge(timestep=dt | units.Myr, use_threading=False)
    wrong.add_system(frozen_code, (frozen,))
    wrong.evolve_model(t_end | units.Myr)
    frozen_err = (
        np.linalg.norm(frozen_code.particles.position.value_in(units.parsec) - ref, axis=1) / size
    )
    assert frozen.time_calls == 0
    assert np.all(frozen_err > 0.1), frozen_err


@pytest.mark.amuse
def test_doubled_potential_makes_bridge_energy_right(ph4_test_stars):
    bg, _, start = ph4_test_stars
    code = start()
    partner = BackgroundPartner(bg, double_potential=True)
    bridge = make_bridge(code, partner, 1.0 / 32.0)
    bridge.evolve_model(0.25 | units.Myr)
    mass = code.particles.mass.value_in(units.MSun)
    pos = code.particles.position.value_in(units.parsec)
    expected = code.potential_energy.value_in(units.MSun * units.kms**2) + np.sum(
        mass * bg.potential(pos, 0.25)
    )
    got = bridge.potential_energy.value_in(units.MSun * units.kms**2)
    assert got == pytest.approx(expected, rel=1e-10)
