"""Enclosed masses, Lagrangian radii and the retention of a homologous collapse."""

import numpy as np
import pytest

from dcaf_extract.analysis.retention import (
    DEFAULT_FRACTIONS,
    enclosed_mass,
    lagrangian_radii,
    radii_about,
    retention,
)
from dcaf_extract.models import plummer


def test_enclosed_mass_matches_brute_force(rng):
    r = rng.uniform(0, 5, 3000)
    m = rng.uniform(0.5, 2, 3000)
    radii = np.array([0.0, 0.3, 1.0, 2.5, 10.0, r[17]])
    got = enclosed_mass(r, m, radii)
    expect = [m[r <= x].sum() for x in radii]
    np.testing.assert_allclose(got, expect, rtol=1e-12)


def test_lagrangian_radii_of_plummer(rng):
    a, n = 2.0, 100_000
    r = radii_about(plummer.sample_positions(n, a, rng, r_max_fraction=1 - 1e-9), np.zeros(3))
    m = np.full(n, 1.0)
    got = lagrangian_radii(r, m, DEFAULT_FRACTIONS)
    np.testing.assert_allclose(got, plummer.lagrangian_radius(DEFAULT_FRACTIONS, a), rtol=0.02)
    # enclosed mass at those radii is the fraction, to one particle
    np.testing.assert_allclose(enclosed_mass(r, m, got), np.array(DEFAULT_FRACTIONS) * n, atol=1)


def test_lagrangian_radii_rejects_bad_fraction():
    with pytest.raises(ValueError, match="fractions"):
        lagrangian_radii(np.ones(3), np.ones(3), [0.0, 0.5])


def test_retention_of_homologous_collapse(rng):
    a0, n = 1.0, 200_000
    pos0 = plummer.sample_positions(n, a0, rng, r_max_fraction=1 - 1e-9)
    m = np.full(n, 1.0 / n)
    r0 = radii_about(pos0, np.zeros(3))
    ri = lagrangian_radii(r0, m, DEFAULT_FRACTIONS)
    m0 = enclosed_mass(r0, m, ri)
    for s in (0.5, 0.8, 1.5):  # every particle moved to s times its radius
        f = retention(enclosed_mass(s * r0, m, ri), m0)
        expect = plummer.enclosed_fraction(ri, s * a0) / plummer.enclosed_fraction(ri, a0)
        # >= 3000 particles inside each radius: Poisson noise below 2%, so 3 sigma
        np.testing.assert_allclose(f, expect, rtol=0.055)
    np.testing.assert_allclose(retention(m0, m0), 1.0)


def test_cell_cumulative_matches_brute_force(rng):
    r = rng.uniform(0.5, 5, 400)
    m = rng.uniform(0.5, 2, 400)
    h = rng.uniform(0.05, 0.8, 400)
    radii = np.array([0.1, 1.0, 2.2, 3.7, 6.0])
    got = enclosed_mass(r, m, radii, cell_size=h)
    expect = [np.sum(m * np.clip((x - r) / h + 0.5, 0, 1)) for x in radii]
    np.testing.assert_allclose(got, expect, rtol=1e-10)
    fr = lagrangian_radii(r, m, [0.1, 0.5, 0.9], cell_size=h)
    np.testing.assert_allclose(
        enclosed_mass(r, m, fr, cell_size=h), np.array([0.1, 0.5, 0.9]) * m.sum(), rtol=1e-10
    )


def test_cells_resolve_plummer_better_than_centres():
    """A Plummer sphere on a coarse uniform grid (cell masses averaged over 4^3 points, as
    the TORCH writer does): spreading each cell over its size beats counting centres."""
    a, h = 1.0, 0.4
    ax = np.arange(-6.0, 6.0, h) + h / 2
    x, y, z = np.meshgrid(ax, ax, ax, indexing="ij")
    pos = np.column_stack((x.ravel(), y.ravel(), z.ravel()))
    r = np.linalg.norm(pos, axis=1)
    sub = (np.arange(4) + 0.5) / 4 * h - h / 2
    m = np.zeros(len(r))
    for dx in sub:
        for dy in sub:
            for dz in sub:
                off = np.linalg.norm(pos + np.array([dx, dy, dz]), axis=1)
                m += plummer.density(off, 1.0, a) * h**3 / 64
    radii = plummer.lagrangian_radius(np.array([0.05, 0.1, 0.25, 0.5]), a)
    exact = plummer.enclosed_mass(radii, 1.0, a)
    cells = np.abs(enclosed_mass(r, m, radii, cell_size=np.full(len(r), h)) / exact - 1)
    centres = np.abs(enclosed_mass(r, m, radii) / exact - 1)
    # measured: cells <= 8.1% (at r_0.05 = 1.4 cells), centres up to 73%
    assert np.max(cells) < 0.09
    assert np.max(cells) < 0.2 * np.max(centres)
