"""Cloud profiles, log-normal fluctuations and point-mass potentials of the rough writer."""

import numpy as np
import pytest

from dcaf_extract.constants import G_PC_KMS2_PER_MSUN
from dcaf_extract.models import clouds, plummer

PROFILES = ("plummer", "uniform", "gaussian")


@pytest.mark.parametrize("name", PROFILES)
def test_profile_is_consistent(name, rng):
    p = clouds.cloud_profile(name)
    a, m = 1.7, 250.0
    # the half-mass radius of the Plummer sphere of the same scale radius (the truncated
    # Plummer: 0.1% of its mass moved inside)
    rel = 1e-3 if name == "plummer" else 1e-6
    assert p.lagrangian_radius(0.5, a) == pytest.approx(plummer.HALF_MASS_OVER_SCALE * a, rel)
    f = np.array([0.05, 0.1, 0.25, 0.5, 0.75, 0.9])
    np.testing.assert_allclose(p.enclosed_fraction(p.lagrangian_radius(f, a), a), f, rtol=1e-6)
    # density integrates to the mass inside each radius
    r = np.linspace(0.0, p.max_radius(a), 200_001)
    shell = 4.0 * np.pi * r**2 * p.density(r, m, a)
    inner = np.concatenate([[0.0], np.cumsum(0.5 * (shell[1:] + shell[:-1]) * np.diff(r))])
    pick = np.searchsorted(r, p.lagrangian_radius(f, a))
    np.testing.assert_allclose(inner[pick], m * p.enclosed_fraction(r[pick], a), rtol=2e-3)
    # gravity is minus the gradient of the potential (radially)
    x = np.array([0.2, 1.0, 2.5, 0.9 * p.max_radius(a), 1.5 * p.max_radius(a)])
    h = 1e-5
    dphi = (p.potential(x + h, m, a) - p.potential(x - h, m, a)) / (2 * h)
    g = p.gravity(np.column_stack([x, 0 * x, 0 * x]), m, a)[:, 0]
    np.testing.assert_allclose(-dphi, g, rtol=1e-5)
    # outside the cloud: a point mass (the truncated Plummer tail aside)
    far = 3.0 * p.max_radius(a)
    assert p.potential(far, m, a) == pytest.approx(-G_PC_KMS2_PER_MSUN * m / far, rel=2e-3)
    # samples follow the enclosed fraction
    pos = p.sample_positions(40_000, a, rng)
    radii = np.linalg.norm(pos, axis=1)
    assert np.all(radii <= p.max_radius(a) * (1 + 1e-12))
    for q in f:
        share = np.mean(radii < p.lagrangian_radius(q, a))
        assert share == pytest.approx(q, abs=4 * np.sqrt(q * (1 - q) / len(radii)))


def test_unknown_profile_is_named():
    with pytest.raises(ValueError, match="cloud profile must be one of"):
        clouds.cloud_profile("isothermal")


def test_lognormal_field_statistics(rng):
    length, sigma = 0.4, 1.0
    field = clouds.LogNormalField(sigma, length, rng, n_cells=48)
    grid = field._field
    assert grid.mean() == pytest.approx(1.0, abs=1e-12)
    lnf = np.log(grid)
    # sigma of ln F, less the 0.13% of the volume above the 3 sigma cap
    assert np.std(lnf) == pytest.approx(sigma, rel=0.05)
    assert field.max == pytest.approx(grid.max())
    # correlation of ln F: exp(-d^2 / 4 length^2), d = 4 cells = 2 length -> 1/e
    g = lnf - lnf.mean()
    corr = np.mean(g * np.roll(g, 4, axis=0)) / np.mean(g * g)
    assert corr == pytest.approx(np.exp(-1.0), abs=0.08)
    # periodic and trilinear: grid points give the grid values, a period away too
    pts = np.array([[0.0, 0.0, 0.0], [3.0, 5.0, 7.0]]) * field.cell
    np.testing.assert_allclose(field(pts), [grid[0, 0, 0], grid[3, 5, 7]], rtol=1e-12)
    box = field.cell * field.n_cells
    np.testing.assert_allclose(field(pts + box), field(pts), rtol=1e-12)
    assert np.all(field(rng.uniform(-box, box, (1000, 3))) <= field.max + 1e-12)


def test_box_mean_is_the_cell_average(rng):
    field = clouds.LogNormalField(1.0, 0.1, rng)
    g = np.linspace(-0.2, 0.2, 41)
    cube = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    centres = rng.uniform(-2.0, 2.0, size=(6, 3))
    brute = np.array([field(cube + c).mean() for c in centres])
    # a 0.4 pc cell holds 8^3 field cells: its mean, not a point value (the two
    # interpolations of the grid differ by a few per cent)
    np.testing.assert_allclose(field.box_mean(centres, 0.4), brute, rtol=0.08)
    assert np.std(field.box_mean(centres, 0.4)) < 0.5 * np.std(field(centres))
    # a cell larger than the periodic box holds the mean, a tiny one the point value
    np.testing.assert_allclose(field.box_mean(centres, 50.0), 1.0, atol=0.01)
    np.testing.assert_allclose(field.box_mean(centres, 1e-4), field(centres), rtol=1e-3)


def test_point_mass_potential_is_the_direct_sum(rng):
    pts = rng.normal(size=(700, 3)) * 3.0 + 40.0
    src = rng.normal(size=(1500, 3)) + 40.0
    m = rng.uniform(0.1, 5.0, 1500)
    d = np.linalg.norm(pts[:, None, :] - src[None], axis=-1)
    want = -G_PC_KMS2_PER_MSUN * (m / np.sqrt(d**2 + 0.02**2)).sum(axis=1)
    got = clouds.point_mass_potential(pts, src, m, softening=0.02)
    np.testing.assert_allclose(got, want, rtol=1e-11)
    single = clouds.point_mass_potential(pts, src, m, softening=0.02, dtype=np.float32)
    np.testing.assert_allclose(single, want, rtol=2e-5)
    assert np.all(clouds.point_mass_potential(pts, src[:0], m[:0], softening=0.02) == 0)
