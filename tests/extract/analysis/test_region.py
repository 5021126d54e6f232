"""The analysis region: the largest 90% stellar-mass radius over the series."""

import numpy as np
import pytest

from dcaf_extract.analysis.region import analysis_center, region_radius, stellar_mass_radius
from dcaf_extract.models import plummer
from dcaf_extract.snapshot import GasData, Snapshot, StarData


def test_stellar_mass_radius_of_plummer(rng):
    pos = plummer.sample_positions(20_000, 0.8, rng, r_max_fraction=1 - 1e-9) + 5.0
    m = rng.uniform(0.5, 1.5, 20_000)
    r90 = stellar_mass_radius(pos, m, np.full(3, 5.0))
    assert r90 == pytest.approx(plummer.lagrangian_radius(0.9, 0.8), rel=0.03)
    assert np.isnan(stellar_mass_radius(np.zeros((0, 3)), np.zeros(0), np.zeros(3)))


def test_region_radius_is_the_largest():
    assert region_radius([np.nan, 1.0, 3.5, 2.0]) == 3.5
    with pytest.raises(ValueError, match="no snapshot holds stars"):
        region_radius([np.nan, np.nan])


def test_center_default_and_given():
    gas = GasData(position=np.zeros((1, 3)), mass=np.ones(1), density=np.ones(1))
    snap = Snapshot(
        path="x",
        code="npz",
        time=0.0,
        gas=gas,
        stars=StarData.empty(),
        center=np.array([1.0, 2.0, 3.0]),
    )
    np.testing.assert_array_equal(analysis_center(snap), [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(analysis_center(snap, (0, 0, 0)), [0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="centre"):
        analysis_center(snap, (1.0, 2.0))
