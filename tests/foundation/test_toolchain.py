"""The compiled AMUSE workers, OpenMPI and the numpy pin work together on this machine."""

import numpy as np
import pytest

from dcaf_sim.amuse_env import worker_channel


def _integrate_plummer(code_class, n, crossing_times, seed, **parameters):
    from amuse.ic.plummer import new_plummer_model
    from amuse.units import nbody_system

    stars = new_plummer_model(n, random=np.random.default_rng(seed))
    code = code_class(channel_type=worker_channel())
    try:
        for name, value in parameters.items():
            setattr(code.parameters, name, value)
        code.particles.add_particles(stars)
        e0 = code.kinetic_energy + code.potential_energy
        # N-body units: the crossing time of a virialised system is 2 sqrt(2) ~ 2.8
        code.evolve_model(crossing_times * 2.0 * np.sqrt(2.0) | nbody_system.time)
        kinetic = code.kinetic_energy
        potential = code.potential_energy
        e1 = kinetic + potential
    finally:
        code.stop()
    return abs((e1 - e0) / e0), kinetic / abs(potential)


@pytest.mark.amuse
def test_ph4_conserves_energy_of_a_virialised_plummer_sphere():
    from amuse.community.ph4 import Ph4
    from amuse.units import nbody_system

    energy_error, virial_ratio = _integrate_plummer(
        Ph4, n=100, crossing_times=3, seed=7, epsilon_squared=(0.01 | nbody_system.length) ** 2
    )
    assert energy_error < 1e-4
    assert virial_ratio == pytest.approx(0.5, abs=0.1)


@pytest.mark.amuse
@pytest.mark.petar
def test_petar_conserves_energy_of_a_virialised_plummer_sphere():
    petar = pytest.importorskip(
        "amuse.community.petar",
        reason="amuse-petar is not installed: pip install 'dcaf[petar]' on a machine with "
        "internet (its build downloads the PeTar, SDAR and FDPS sources)",
    )
    energy_error, virial_ratio = _integrate_plummer(petar.Petar, n=100, crossing_times=3, seed=7)
    assert energy_error < 1e-4
    assert virial_ratio == pytest.approx(0.5, abs=0.1)


@pytest.mark.amuse
def test_workers_are_not_pinned_to_one_core():
    """OpenMPI binds spawned workers to core 0 by default: side-by-side runs would share it."""
    import os

    from amuse.community.ph4 import Ph4

    cpus = os.sched_getaffinity(0)
    if len(cpus) < 2:
        pytest.skip("needs at least 2 CPUs to tell binding from no binding")
    codes = [Ph4(channel_type=worker_channel()) for _ in range(2)]
    try:
        import psutil

        workers = [
            p for p in psutil.Process().children(recursive=True) if "ph4_worker" in p.name()
        ]
        assert len(workers) == 2
        for worker in workers:
            assert set(worker.cpu_affinity()) == cpus
    finally:
        for code in codes:
            code.stop()
