"""The gas budget's pieces on data whose answer is known (docs/method.md 1.2.2, 1.5.3):
the flow through a sphere, the frame it is measured in, the stars' growth and mergers."""

import numpy as np
import pytest

from dcaf_extract.analysis.per_snapshot import gas_arrays, inflow_rates
from dcaf_extract.analysis.sink_history import conservation, find_mergers, mass_growth_inside
from dcaf_extract.constants import MYR_PER_PC_PER_KMS
from dcaf_extract.fits.quality import Quality
from dcaf_extract.snapshot import GasData, Snapshot, StarData


def uniform_sphere(rng, n, radius):
    """n equal-mass points uniform in a sphere, pc."""
    r = radius * rng.uniform(0, 1, n) ** (1 / 3)
    u = rng.normal(size=(n, 3))
    return r[:, None] * u / np.linalg.norm(u, axis=1)[:, None]


def test_the_flow_through_a_sphere_is_4_pi_r2_rho_v(rng):
    """A uniform sphere (1e6 Msun in 10 pc) expanding at 2 km/s: the net inflow through
    R is -4 pi R^2 rho v, to the sampling noise of the shell (1.5e4 elements and more:
    under 1%)."""
    n, big, v0 = 400_000, 10.0, 2.0
    x = uniform_sphere(rng, n, big)
    mass = np.full(n, 1e6 / n)
    r = np.linalg.norm(x, axis=1)
    vr = np.full(n, v0)
    rho = 1e6 / (4 / 3 * np.pi * big**3)
    radii = np.array([4.0, 6.0, 8.0])
    want = -4 * np.pi * radii**2 * rho * v0 / MYR_PER_PC_PER_KMS  # Msun/Myr
    np.testing.assert_allclose(inflow_rates(r, mass, vr, radii), want, rtol=0.03)
    # inward at 2 km/s: the same flow, inward
    np.testing.assert_allclose(inflow_rates(r, mass, -vr, radii), -want, rtol=0.03)


def test_the_spheres_move_with_the_cloud(rng):
    """The same expanding cloud drifting at 5 km/s: about a centre that follows it, the
    flow is the expansion's; in the simulation frame it would be the drift's too."""
    n = 100_000
    x = uniform_sphere(rng, n, 10.0)
    v = 2.0 * x / np.linalg.norm(x, axis=1)[:, None]
    drift = np.array([5.0, 0.0, 0.0])
    gas = GasData(position=x, mass=np.full(n, 10.0), density=np.ones(n), velocity=v + drift)
    snap = Snapshot(
        path="mem", code="mem", time=0.0, gas=gas, stars=StarData.empty(), center=np.zeros(3)
    )
    moving = gas_arrays(snap, np.zeros(3), center_moves=True)
    np.testing.assert_allclose(moving["radial_velocity"], 2.0, atol=0.05)
    fixed = gas_arrays(snap, np.zeros(3), center_moves=False)
    assert np.std(fixed["radial_velocity"]) > 2.0  # the drift's component along r


def _stars(ids, masses, positions):
    return {
        "id": np.asarray(ids, dtype=np.int64),
        "mass": np.asarray(masses, dtype=float),
        "position": np.asarray(positions, dtype=float).reshape(-1, 3),
    }


def test_a_merger_is_not_accretion_and_a_lost_star_is_not_a_merger():
    """B (0.5 Msun) merges into its neighbour A, which also accretes 0.1 Msun; C (0.4)
    leaves with no one growing enough; D forms. Inside 1 pc the stars gained 0.1 (A) +
    0.3 (D)."""
    s0 = _stars([1, 2, 3], [1.0, 0.5, 0.4], [[0.1, 0, 0], [0.15, 0, 0], [0.5, 0, 0]])
    s1 = _stars([1, 4], [1.6, 0.3], [[0.12, 0, 0], [0.3, 0, 0]])
    gone = find_mergers([s0, s1])
    by = {d.id: d for d in gone}
    assert by[2].merged_into == 1 and by[2].snapshot == 1 and by[2].mass == 0.5
    assert by[3].merged_into == -1  # A's growth (0.6) went to B first: C left
    growth = mass_growth_inside([s0, s1], [1.0, 0.2], gone)
    np.testing.assert_allclose(growth[1], [0.4, 0.1], atol=1e-12)
    np.testing.assert_allclose(growth[0], [1.9, 1.5], atol=1e-12)  # the stars at the start
    # without the merger found, A's jump would count B's mass as accretion
    np.testing.assert_allclose(mass_growth_inside([s0, s1], [1.0])[1], [0.9], atol=1e-12)


def test_two_sinks_lost_into_one_and_conservation():
    s0 = _stars([1, 2, 3], [2.0, 0.4, 0.3], [[0, 0, 0], [0.01, 0, 0], [0, 0.01, 0]])
    s1 = _stars([1], [2.7], [[0, 0, 0]])
    gone = find_mergers([s0, s1])
    assert {d.id: d.merged_into for d in gone} == {2: 1, 3: 1}
    change, failing = conservation([10.0, 9.3, 9.0], [2.7, 3.4, 3.4])
    np.testing.assert_allclose(change, [0.0, 0.0, -0.3 / 12.7], atol=1e-15)
    assert failing.tolist() == [2]


def test_flags_keep_the_most_severe_and_derived_parameters_inherit():
    q = Quality()
    q.mark("t_ge", "bound", "at the last snapshot")
    q.mark("t_ge", "accretion", "the stars took it")
    q.mark("t_ge", "few_stars", "irrelevant")
    cols = q.columns()
    assert cols["t_ge_flag"] == "accretion" and cols["tau_col_flag"] == "accretion"
    assert cols["t_exp_flag"] == "ok"
    assert cols["notes"].count("t_ge: ") == 3
    with pytest.raises(ValueError, match="unknown flag"):
        q.mark("t_exp", "dubious", "no such flag")
