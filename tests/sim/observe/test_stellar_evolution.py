"""SSE through AMUSE: the grid, its interpolation, remnants, the cache."""

import numpy as np
import pytest

from dcaf_sim.observe import stellar_evolution as se

pytestmark = pytest.mark.amuse


def test_zero_age_sun_and_grid_shape(sse_grid):
    assert sse_grid.ages[0] == 0.0 and sse_grid.ages[-1] == pytest.approx(10.0)
    assert sse_grid.luminosity.shape == (len(sse_grid.ages), se.DEFAULT_N_MASSES)
    p = sse_grid.properties(np.array([1.0]), 0.0)
    # Tout et al. (1996) zero-age main sequence at Z = 0.02: 0.698 Lsun, 0.888 Rsun
    assert p.luminosity[0] == pytest.approx(0.698, rel=0.03)
    assert p.radius[0] == pytest.approx(0.888, rel=0.03)
    assert not p.dark[0]


def test_interpolation_matches_direct_evolution(sse_grid):
    masses = np.array([0.13, 0.77, 2.9, 11.3, 27.0])
    ages = np.array([0.0, 3.33, 7.77])
    direct = se.evolve_grid(masses, ages)
    for i, age in enumerate(ages):
        p = sse_grid.properties(masses, age)
        np.testing.assert_array_equal(p.stellar_type, direct.stellar_type[i])
        remnant = np.isin(direct.stellar_type[i], se.REMNANT_TYPES)
        np.testing.assert_array_equal(p.dark, remnant)
        lit = ~remnant
        assert lit.sum() >= 4
        np.testing.assert_allclose(p.luminosity[lit], direct.luminosity[i][lit], rtol=0.02)
        np.testing.assert_allclose(p.temperature[lit], direct.temperature[i][lit], rtol=0.01)
        np.testing.assert_allclose(p.radius[lit], direct.radius[i][lit], rtol=0.02)
        np.testing.assert_allclose(p.mass[lit], direct.mass[i][lit], rtol=0.01)
    assert np.isin(direct.stellar_type[-1, -1], se.REMNANT_TYPES)  # 27 Msun is gone by 7.8 Myr


def test_massive_stars_die_and_out_of_grid_is_dark(sse_grid):
    p = sse_grid.properties(np.array([40.0, 40.0, 0.05, 400.0]), np.array([1.0, 9.5, 1.0, 1.0]))
    assert not p.dark[0] and p.luminosity[0] > 1e5  # an O star at 1 Myr
    assert p.dark[1] and p.stellar_type[1] in se.REMNANT_TYPES and np.isnan(p.luminosity[1])
    assert p.dark[2] and p.dark[3] and list(p.stellar_type[2:]) == [-1, -1]


def test_grid_is_cached_and_ages_checked(sse_grid):
    before = se.stellar_grid.cache_info()
    again = se.stellar_grid(7.5)  # rounds up to the same 10 Myr grid
    assert again is sse_grid
    assert se.stellar_grid.cache_info().misses == before.misses
    with pytest.raises(ValueError, match="beyond the stellar grid"):
        sse_grid.properties(np.array([1.0]), 12.0)
    with pytest.raises(ValueError, match="ages must be"):
        se.evolve_grid([1.0, 2.0], [1.0, 0.5])
    with pytest.raises(ValueError, match="metallicity"):
        se.evolve_grid([1.0, 2.0], [0.0, 1.0], metallicity=0.5)
