"""Equal-volume shells, their statistics and the potential offset, against an analytic Plummer."""

import numpy as np
import pytest

from dcaf_extract.analysis.retention import radii_about
from dcaf_extract.analysis.shells import (
    equal_volume_edges,
    potential_offset,
    radial_profile,
    shell_mass_density,
    shell_rms_radius,
    shell_statistics,
    shell_volumes,
)
from dcaf_extract.models import plummer


def test_edges_have_equal_volumes():
    edges = equal_volume_edges(3.0, 16)
    assert edges[0] == 0.0 and edges[-1] == 3.0
    vol = shell_volumes(edges)
    np.testing.assert_allclose(vol, 4 / 3 * np.pi * 27.0 / 16, rtol=1e-12)


@pytest.mark.parametrize("bad", [0.0, -1.0, np.inf])
def test_edges_reject_bad_radius(bad):
    with pytest.raises(ValueError, match="r_max"):
        equal_volume_edges(bad, 4)


def test_mean_density_matches_plummer(rng):
    m_tot, a, n = 1000.0, 1.0, 200_000
    pos = plummer.sample_positions(n, a, rng)
    mass = np.full(n, m_tot * 0.999 / n)
    r = radii_about(pos, np.zeros(3))
    edges = equal_volume_edges(3.0 * a, 10)
    dens, shell_mass = shell_mass_density(r, mass, edges)
    expect = m_tot * np.diff(plummer.enclosed_fraction(edges, a)) / shell_volumes(edges)
    # Poisson noise: >= 2000 particles per shell here, so a few per cent at most
    np.testing.assert_allclose(dens, expect, rtol=0.06)
    assert np.sum(shell_mass) == pytest.approx(np.sum(mass[r < 3.0]), rel=1e-12)


def test_percentiles_match_numpy_per_shell(rng):
    r = rng.uniform(0, 2.0, 5000)
    v = rng.lognormal(size=5000)
    edges = equal_volume_edges(1.8, 7)
    stats = shell_statistics(r, v, edges, weights=np.ones_like(v))
    k = np.searchsorted(edges, r, side="right") - 1
    for j in range(7):
        sel = k == j
        np.testing.assert_allclose(
            stats.percentiles[:, j], np.percentile(v[sel], [0, 25, 50, 75, 100]), rtol=1e-12
        )
        assert stats.count[j] == sel.sum()
        assert stats.mean[j] == pytest.approx(v[sel].mean(), rel=1e-12)


def test_empty_shells_are_nan():
    stats = shell_statistics(np.array([0.1]), np.array([5.0]), equal_volume_edges(1.0, 3))
    assert stats.count.tolist() == [1, 0, 0]
    assert np.isnan(stats.percentiles[:, 1:]).all() and np.isnan(stats.mean[1:]).all()
    assert np.all(stats.percentiles[:, 0] == 5.0)


def test_density_percentiles_bracketed_by_edges(rng):
    a, n = 0.5, 50_000
    r = radii_about(plummer.sample_positions(n, a, rng), np.zeros(3))
    rho = plummer.density(r, 100.0, a)
    edges = equal_volume_edges(1.5, 8)
    stats = shell_statistics(r, rho, edges)
    # density falls with r: shell min >= rho(outer edge), max <= rho(inner edge)
    assert np.all(stats.percentiles[0] >= plummer.density(edges[1:], 100.0, a) * (1 - 1e-12))
    assert np.all(stats.percentiles[-1] <= plummer.density(edges[:-1], 100.0, a) * (1 + 1e-12))
    assert np.all(np.diff(stats.percentiles, axis=0) >= 0)


def test_potential_recovered_up_to_constant(rng):
    m_tot, a, n, c0 = 500.0, 0.8, 100_000, -3.7
    r = radii_about(plummer.sample_positions(n, a, rng), np.zeros(3))
    mass = np.full(n, m_tot / n)
    phi = plummer.potential(r, m_tot, a) + c0
    edges = equal_volume_edges(2.5, 12)
    stats = shell_statistics(r, phi, edges, weights=mass)
    # the model averaged over the same elements and weights: the comparison is exact
    model = shell_statistics(r, plummer.potential(r, m_tot, a), edges, weights=mass).mean
    c, rms = potential_offset(stats.mean, model)
    depth = -plummer.potential(0.0, m_tot, a)
    assert c == pytest.approx(c0, abs=1e-9 * depth)
    assert rms < 1e-9 * depth
    # a wrong scale radius leaves a residual a constant cannot remove
    wrong = shell_statistics(r, plummer.potential(r, m_tot, 1.2 * a), edges, weights=mass).mean
    _, rms_wrong = potential_offset(stats.mean, wrong)
    assert rms_wrong > 1e-2 * depth
    # the model at the shells' rms radius is a second-order approximation of the average
    r_eff = shell_rms_radius(r, mass, edges)
    c_eff, _ = potential_offset(stats.mean[1:], plummer.potential(r_eff[1:], m_tot, a))
    assert c_eff == pytest.approx(c0, abs=1e-3 * depth)


def test_radial_profile_matches_separate_functions(rng):
    n = 20_000
    r = np.abs(rng.normal(0, 1.0, n))
    m = rng.uniform(0.5, 2.0, n)
    v = rng.lognormal(size=n)
    w = rng.normal(size=n)
    edges = equal_volume_edges(2.5, 9)
    prof = radial_profile(r, m, edges, {"v": v, "w": w}, percentile_of=["v"])
    dens, shell_mass = shell_mass_density(r, m, edges)
    sv = shell_statistics(r, v, edges, weights=m)
    sw = shell_statistics(r, w, edges, weights=m)
    np.testing.assert_array_equal(prof.count, sv.count)
    np.testing.assert_allclose(prof.shell_mass, shell_mass, rtol=1e-12)
    np.testing.assert_allclose(prof.mean_density, dens, rtol=1e-12)
    np.testing.assert_allclose(prof.rms_radius, shell_rms_radius(r, m, edges), rtol=1e-12)
    np.testing.assert_allclose(prof.means["v"], sv.mean, rtol=1e-12)
    np.testing.assert_allclose(prof.means["w"], sw.mean, rtol=1e-10)
    np.testing.assert_array_equal(prof.percentiles["v"], sv.percentiles)
    assert "w" not in prof.percentiles
    # empty shells
    empty = radial_profile(np.array([0.1]), np.ones(1), edges, {"v": np.ones(1)})
    assert empty.count.tolist() == [1] + [0] * 8
    assert np.isnan(empty.percentiles["v"][:, 1:]).all() and np.isnan(empty.means["v"][1:]).all()
