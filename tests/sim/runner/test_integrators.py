"""The integrator interface on real AMUSE workers (ph4), and PeTar's install hint."""

import numpy as np
import pytest

from dcaf_sim.integrators import make_integrator
from dcaf_sim.integrators.petar import PETAR_INSTALL_HINT, PetarMissingError, petar_available


def _plummer_like(rng, n=64):
    x = rng.normal(scale=0.5, size=(n, 3))
    v = rng.normal(scale=0.5, size=(n, 3))
    return np.arange(n), np.full(n, 2.0), x - x.mean(0), v - v.mean(0)


@pytest.mark.amuse
def test_ph4_settings_state_and_exact_time(rng):
    from amuse.units import nbody_system, units

    ids, m, x, v = _plummer_like(rng)
    with make_integrator("ph4", mass_scale=128.0, softening=0.01, time_origin=2.0) as code:
        p = code.parameters()
        assert p["initial_timestep_fac"] == 0.25 and p["converter_time_myr"] == 1.0
        assert code.code.parameters.initial_timestep_fac == 0.25
        eps2 = code.code.parameters.epsilon_squared.value_in(units.parsec**2)
        assert eps2 == pytest.approx(1e-4, rel=1e-12)
        conv = code.converter
        assert conv.to_si(1 | nbody_system.time).value_in(units.Myr) == pytest.approx(1.0, 1e-15)
        code.add_stars(ids, m, x, v)
        st = code.get_state()
        np.testing.assert_allclose(st["position"], x, rtol=0, atol=1e-14)
        np.testing.assert_allclose(st["velocity"], v, rtol=0, atol=1e-14)
        np.testing.assert_array_equal(st["id"], ids)
        e0 = code.kinetic_energy() + code.potential_energy()
        assert code.kinetic_energy() == pytest.approx(0.5 * np.sum(m * np.sum(v * v, 1)), 1e-13)
        code.evolve(2.375)  # run clock; the code's own clock reads 0.375 Myr
        # the 1-Myr converter and the exact time view: block times hit 0.375 exactly
        assert code.code.legacy_interface.get_time()["time"] == 0.375
        assert code.model_time == 2.375
        code.bridge_view().evolve_model(0.5 | units.Myr)
        assert code.code.legacy_interface.get_time()["time"] == 0.5
        e1 = code.kinetic_energy() + code.potential_energy()
        assert abs(e1 / e0 - 1) < 1e-5
        moved = code.get_positions()
        assert np.abs(moved - x).max() > 1e-3  # it did integrate
        code.set_state(position=x, velocity=-v)
        st = code.get_state()
        np.testing.assert_allclose(st["position"], x, rtol=0, atol=1e-14)
        np.testing.assert_allclose(st["velocity"], -v, rtol=0, atol=1e-14)
        assert code.n_stars == 64 and code.step_count() > 0
    assert code.code is None  # the context manager stopped the worker


def test_unknown_integrator():
    with pytest.raises(ValueError, match=r"integrator must be one of 'ph4'.* got 'no-such-code'"):
        make_integrator("no-such-code", mass_scale=1.0, softening=0.0)


def test_petar_missing_gives_install_hint(monkeypatch):
    import dcaf_sim.integrators.petar as petar_module

    def missing():
        raise PetarMissingError(PETAR_INSTALL_HINT)

    monkeypatch.setattr(petar_module, "_import_petar", missing)
    assert not petar_available()
    with pytest.raises(PetarMissingError, match=r"pip install 'dcaf\[petar\]'"):
        make_integrator("petar", mass_scale=100.0, softening=0.0)
    assert "pip install amuse-petar" in PETAR_INSTALL_HINT


@pytest.mark.amuse
@pytest.mark.petar
def test_petar_takes_stars_after_a_lone_first_star(rng):
    """The crash: PeTar evolved with one star, then given more (integrators/petar.py)."""
    from amuse.units import units

    ids, m, x, v = _plummer_like(rng)
    with make_integrator(
        "petar", mass_scale=128.0, r_out=0.01, r_bin=0.0008, dt_soft=2.0**-10
    ) as code:
        legacy = code.code.legacy_interface
        assert legacy.get_tree_step()["dt_soft"] == 2.0**-10  # exact, not 2^-11
        assert code.code.parameters.r_out.value_in(units.parsec) == pytest.approx(0.01, 1e-12)
        assert code.code.parameters.r_search_min.value_in(units.parsec) == pytest.approx(0.02)
        code.add_stars(ids[:1], m[:1], x[:1], v[:1])
        code.evolve(2.0**-6)
        lone = code.get_state()
        code.add_stars(ids[1:], m[1:], x[1:], v[1:])
        assert code.restarts == 1  # a fresh worker took the lone star and the newcomers
        assert legacy is not code.code.legacy_interface
        assert code.code.legacy_interface.get_time()["time"] == 2.0**-6  # the clock goes on
        st = code.get_state()
        np.testing.assert_array_equal(st["id"], ids)
        np.testing.assert_allclose(st["position"][0], lone["position"][0], rtol=1e-14)
        np.testing.assert_allclose(st["velocity"][0], lone["velocity"][0], rtol=1e-14)
        e0 = code.kinetic_energy() + code.potential_energy()
        code.evolve(0.25)
        assert code.model_time == pytest.approx(0.25, abs=1e-15)
        e1 = code.kinetic_energy() + code.potential_energy()
        assert abs(e1 / e0 - 1) < 1e-4
        n_workers = code.restarts
        code.add_stars([999], [1.0], [[0.1, 0.2, 0.3]], [[0.0, 0.1, 0.0]])  # 64 stars: no restart
        code.evolve(0.25 + 2.0**-6)
        assert code.restarts == n_workers and code.n_stars == 65


def test_a_worker_that_dies_while_starting_is_recognised():
    from amuse.support.exceptions import CodeException

    from dcaf_sim.integrators.base import Integrator, WorkerDiedError

    try:
        try:
            raise TimeoutError("timed out")
        except TimeoutError:
            raise CodeException("could not connect to worker, worker process terminated")  # noqa: B904
    except CodeException as exc:
        died = Integrator.start_failure("ph4", exc)
    assert isinstance(died, WorkerDiedError) and isinstance(died, ConnectionError)
    assert died.code == "ph4" and "worker process terminated" in str(died)
    assert Integrator.start_failure("ph4", ValueError("bad parameter")) is None
