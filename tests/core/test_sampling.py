"""IMF and birth-velocity sampling against their defining distributions."""

import numpy as np
import pytest

from dcaf_extract.models import sampling


def test_kroupa_masses_stay_in_range_and_have_the_right_slopes(rng):
    m = sampling.sample_kroupa_masses(200000, rng)
    assert m.min() >= 0.08 and m.max() <= 150.0
    # fraction below the 0.5 Msun break, from the piecewise integral of the IMF:
    # c1 = 1 on [0.08, 0.5] with alpha 1.3, c2 = 0.5 on [0.5, 150] with alpha 2.3
    low = (0.08**-0.3 - 0.5**-0.3) / 0.3
    high = 0.5 * (0.5**-1.3 - 150.0**-1.3) / 1.3
    assert np.mean(m < 0.5) == pytest.approx(low / (low + high), abs=0.005)
    # mean mass of the 0.08-150 Kroupa IMF is 0.59 Msun (analytic, from the same integrals)
    mean = ((0.5**0.7 - 0.08**0.7) / 0.7 + 0.5 * (0.5**-0.3 - 150**-0.3) / 0.3) / (low + high)
    assert m.mean() == pytest.approx(mean, rel=0.03)


def test_masses_to_total_overshoot_by_less_than_the_last_star(rng):
    m = sampling.sample_masses_to_total(1000.0, rng)
    assert m.sum() >= 1000.0
    assert m.sum() - m[-1] < 1000.0
    with pytest.raises(ValueError, match="total stellar mass"):
        sampling.sample_masses_to_total(-1.0, rng)


def test_same_seed_same_realization():
    a = sampling.sample_masses_to_total(300.0, np.random.default_rng(5))
    b = sampling.sample_masses_to_total(300.0, np.random.default_rng(5))
    c = sampling.sample_masses_to_total(300.0, np.random.default_rng(6))
    np.testing.assert_array_equal(a, b)
    assert len(a) != len(c) or not np.array_equal(a, c)


def test_birth_velocities_follow_the_power_law_dispersion(rng):
    sigma0, radius, kappa = 1.2, 2.0, 1.2
    pos = sampling.sample_birth_positions(60000, radius, rng)
    vel = sampling.sample_birth_velocities(pos, sigma0, radius, kappa, rng)
    r = np.linalg.norm(pos, axis=1)
    for lo, hi in ((0.5, 1.0), (2.0, 3.0), (5.0, 8.0)):
        sel = (r > lo) & (r < hi)
        expected = np.sqrt(
            np.mean(sampling.dispersion_profile(r[sel], sigma0, radius, kappa) ** 2)
        )
        assert np.std(vel[sel]) == pytest.approx(expected, rel=0.03)
