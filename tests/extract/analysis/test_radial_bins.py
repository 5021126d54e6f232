"""The one-search radial statistics against the plain reference implementations.

:class:`dcaf_extract.analysis.radial_bins.RadialBins` (a lookup-table search, sums per interval)
replaced a ``searchsorted`` per statistic; these tests hold it to the straightforward
versions that remain in the package (``np.searchsorted``, ``enclosed_mass``,
``shell_statistics``, ``cell_cumulative``, the bootstrap's ``bin_statistics``), with
elements placed exactly on every boundary and cell border.
"""

import numpy as np
import pytest

from dcaf_extract.analysis.per_snapshot import _bin_statistics, analyse_gas_arrays
from dcaf_extract.analysis.radial_bins import Locator, RadialBins, spread_enclosed
from dcaf_extract.analysis.retention import cell_cumulative, enclosed_mass
from dcaf_extract.analysis.shells import (
    PERCENTILES,
    equal_volume_edges,
    shell_mass_density,
    shell_rms_radius,
    shell_statistics,
)
from dcaf_extract.bootstrap import bin_statistics

POINTS = np.array([0.5, 0.8, 1.2, 1.9, 2.9, 4.2, 1.9, 6.0, np.inf])


def _radii(rng, n, edges, points):
    """Heavy-tailed radii with some exactly on the edges, the points and next to them."""
    r = np.abs(rng.standard_cauchy(n)) * 2.0
    on = np.concatenate((edges, points[np.isfinite(points)]))
    r[: 3 * len(on)] = np.concatenate((on, np.nextafter(on, 0), np.nextafter(on, np.inf)))
    return r


@pytest.mark.parametrize("seed", range(4))
def test_locator_is_searchsorted(seed):
    rng = np.random.default_rng(seed)
    bounds = np.sort(rng.uniform(-1.0, 10.0, rng.integers(1, 40)))
    if seed % 2:
        bounds = np.sort(np.append(bounds, [0.0, 0.0, np.inf]))  # a repeated bound, inf
    loc = Locator(bounds, cells=int(rng.integers(16, 4000)))
    assert loc.table is not None
    finite = bounds[np.isfinite(bounds)]
    borders = np.arange(loc.cells + 1) / loc.scale  # the table's cell borders
    on = np.concatenate((finite, borders))
    x = np.concatenate(
        (rng.uniform(-2.0, 12.0, 20_000), on, np.nextafter(on, -np.inf), np.nextafter(on, np.inf))
    )
    rng.shuffle(x)
    for side in ("left", "right"):
        np.testing.assert_array_equal(loc(x, side), np.searchsorted(bounds, x, side))
    # NaN and inf fall back to searchsorted for the whole array
    y = np.append(x, [np.nan, np.inf])
    np.testing.assert_array_equal(loc(y, "right"), np.searchsorted(bounds, y, "right"))


def test_radial_bins_match_reference(rng):
    edges = equal_volume_edges(6.0, 20)
    r = _radii(rng, 200_000, edges, POINTS)
    m = rng.uniform(0.5, 2.0, len(r))
    v = rng.lognormal(size=len(r))
    bins = RadialBins(r, edges, POINTS)
    assert bins.index.dtype == np.int8
    np.testing.assert_allclose(
        bins.enclosed(bins.bin_sum(m)), enclosed_mass(r, m, POINTS), rtol=1e-12
    )
    np.testing.assert_array_equal(bins.enclosed(bins.bin_count), [np.sum(r <= p) for p in POINTS])
    stats = shell_statistics(r, v, edges, weights=m)
    np.testing.assert_array_equal(bins.shell_count, stats.count)
    _, shell_mass = shell_mass_density(r, m, edges)
    np.testing.assert_allclose(bins.shells(bins.bin_sum(m)), shell_mass, rtol=1e-12)
    np.testing.assert_allclose(
        bins.shells(bins.bin_sum(m, v)) / shell_mass, stats.mean, rtol=1e-12
    )
    np.testing.assert_allclose(
        np.sqrt(bins.shells(bins.bin_sum(m, r, r)) / shell_mass),
        shell_rms_radius(r, m, edges),
        rtol=1e-12,
    )
    np.testing.assert_allclose(
        bins.shells(bins.bin_sum(m, of_r=np.sqrt)),
        shell_statistics(r, np.sqrt(r), edges, weights=m).mean * shell_mass,
        rtol=1e-12,
    )
    # the percentiles are the same order statistics: equal to the last bit
    np.testing.assert_array_equal(bins.shell_percentiles(v, PERCENTILES), stats.percentiles)


def test_far_blocks_summed_alike(rng):
    """Elements in radius order: whole blocks beyond every boundary take the fast sum."""
    edges = equal_volume_edges(6.0, 20)
    r = np.sort(_radii(rng, 200_000, edges, POINTS))
    m = rng.uniform(0.5, 2.0, len(r))
    h = rng.uniform(0.01, 1.5, len(r))
    bins = RadialBins(r, edges, POINTS, block=4096)
    assert len(bins._far_blocks) > 5
    np.testing.assert_allclose(
        bins.enclosed(bins.bin_sum(m)), enclosed_mass(r, m, POINTS), rtol=1e-12
    )
    np.testing.assert_array_equal(bins.bin_count.sum(), len(r))
    np.testing.assert_allclose(bins.bin_sum(m).sum(), m.sum(), rtol=1e-12)
    q = np.concatenate((POINTS[:-1], edges))
    x, m_at = cell_cumulative(r, m, h)
    np.testing.assert_allclose(
        spread_enclosed(r, m, h, q), np.interp(q, x, m_at, left=0.0), rtol=1e-10
    )


def test_spread_enclosed_is_the_cell_profile(rng):
    edges = equal_volume_edges(6.0, 20)
    r = _radii(rng, 100_000, edges, POINTS)
    m = rng.uniform(0.5, 2.0, len(r))
    h = rng.uniform(0.01, 1.5, len(r))
    q = np.concatenate((POINTS[:-1], edges, [1e-3, 1e3]))
    x, m_at = cell_cumulative(r, m, h)
    reference = np.interp(q, x, m_at, left=0.0)
    np.testing.assert_allclose(spread_enclosed(r, m, h, q), reference, rtol=1e-10)
    with pytest.raises(ValueError, match="positive"):
        spread_enclosed(r, m, np.where(h > 1.0, 0.0, h), q)


@pytest.mark.parametrize("spread", [False, True])
def test_bootstrap_bins_from_the_same_search(rng, spread):
    edges = equal_volume_edges(6.0, 20)
    r = _radii(rng, 50_000, edges, POINTS)
    m = rng.uniform(0.5, 2.0, len(r))
    h = rng.uniform(0.01, 0.5, len(r)) if spread else None
    bins = RadialBins(r, edges, POINTS)
    enclosed = spread_enclosed(r, m, h, POINTS) if spread else None
    got = _bin_statistics(bins, m, bins.bin_sum(m), enclosed)
    want = bin_statistics(r, m, POINTS, cell_size=h, enclosed=enclosed)
    assert got.keys() == want.keys()
    for key in ("bin_order", "bin_edges", "bin_count", "bin_spread"):
        np.testing.assert_array_equal(got[key], want[key])
    for key in ("bin_mass", "bin_mass2", "bin_mass2_r2"):
        np.testing.assert_allclose(got[key], want[key], rtol=1e-12)


@pytest.mark.parametrize("amr", [False, True])
def test_analysis_matches_the_separate_statistics(rng, amr):
    """The per-snapshot analysis against its statistics computed one reference at a time."""
    edges = equal_volume_edges(6.0, 20)
    radii = np.array([0.5, 0.8, 1.2, 1.9, 2.9, 4.2])
    r = _radii(rng, 100_000, edges, radii)
    m = rng.uniform(0.5, 2.0, len(r))
    arrays = {
        "time": 1.0,
        "r": r,
        "mass": m,
        "density": rng.lognormal(size=len(r)),
        "potential": -rng.lognormal(size=len(r)),
    }
    h = None
    if amr:
        h = arrays["cell_size"] = rng.uniform(0.01, 0.5, len(r))
    out = analyse_gas_arrays(arrays, radii=radii, r_cal=1.7, edges=edges)
    points = np.append(radii, [1.7, 6.0])
    enclosed = enclosed_mass(r, m, points, cell_size=h)
    np.testing.assert_allclose(out["enclosed"], enclosed[:-2], rtol=1e-10)
    assert out["enclosed_cal"] == pytest.approx(enclosed[-2], rel=1e-10)
    assert out["gas_mass_region"] == pytest.approx(enclosed[-1], rel=1e-10)
    shell_mass = (
        np.diff(enclosed_mass(r, m, edges, cell_size=h))
        if amr
        else shell_mass_density(r, m, edges)[1]
    )
    np.testing.assert_allclose(out["shell_mass"], shell_mass, rtol=1e-9)
    dens = shell_statistics(r, arrays["density"], edges, weights=m)
    pot = shell_statistics(r, arrays["potential"], edges, weights=m)
    np.testing.assert_array_equal(out["count"], dens.count)
    np.testing.assert_array_equal(out["density_percentiles"], dens.percentiles)
    np.testing.assert_array_equal(out["potential_percentiles"], pot.percentiles)
    np.testing.assert_allclose(out["potential_mean"], pot.mean, rtol=1e-12)
    np.testing.assert_allclose(out["rms_radius"], shell_rms_radius(r, m, edges), rtol=1e-12)
