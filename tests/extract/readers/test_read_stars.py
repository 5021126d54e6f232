"""Stars-only reads: ``read_stars`` gives exactly the stars, time and centre of a full read."""

import shutil

import h5py
import numpy as np
import pytest

from dcaf_extract import synthetic
from dcaf_extract.formats import flash_cells, gadget_read, starforge
from dcaf_extract.formats import torch as tf
from dcaf_extract.snapshot.series import SnapshotSeries

from .conftest import read_cached


def _assert_same_stars(a, b):
    """Stars-only snapshot ``a`` against full read ``b``: bit for bit, empty gas."""
    assert a.gas.n == 0 and a.gas.position.shape == (0, 3)
    assert a.time == b.time
    np.testing.assert_array_equal(a.center, b.center)
    assert a.stars.n == b.stars.n
    for name in ("id", "position", "velocity", "mass", "formation_time"):
        np.testing.assert_array_equal(getattr(a.stars, name), getattr(b.stars, name))
    assert a.stars.id.dtype == np.int64
    if b.sinks is not None:
        for name in ("id", "position", "velocity", "mass", "formation_time"):
            np.testing.assert_array_equal(getattr(a.sinks, name), getattr(b.sinks, name))


@pytest.fixture(scope="module")
def torch_series(tmp_path_factory, gas_model):
    return synthetic.write_series(
        tmp_path_factory.mktemp("torch") / "run",
        layout="torch",
        gas=gas_model,
        stars=synthetic.StarFormation(M_star=40.0),
        times_myr=synthetic.default_times(gas_model, 3),
        seed=5,
        torch_options={"max_level": 2},
    )


@pytest.mark.parametrize("layout", ["single", "multi"])
def test_starforge_read_stars_equals_full_read(layout, request, times):
    series = request.getfixturevalue(layout)
    s = SnapshotSeries.open(series.directory)
    for i in range(len(times)):
        full = read_cached(series.paths[i], engine="yt")
        _assert_same_stars(s.read_stars(i), full)
        _assert_same_stars(starforge.read_stars(series.paths[i], engine="h5py"), full)
    # before the first star: no PartType5 group, zero stars
    first = s.read_stars(0)
    assert first.stars.n == 0 and s.n_stars(0) == 0
    assert s.read_stars(3).stars.n == np.sum(series.births.t_birth <= times[3] + 1e-9) > 0
    assert s.t0_index == 1


def test_starforge_read_stars_h5py_engine_and_given_centre(multi):
    s = SnapshotSeries.open(multi.directory, engine="h5py", center=(1.0, 2.0, 3.0))
    a, b = s.read_stars(4), s[4]
    assert b.meta["engine"] == "h5py" and a.meta["stars_only"]
    _assert_same_stars(a, b)
    np.testing.assert_array_equal(a.center, [1.0, 2.0, 3.0])


def test_starforge_centre_without_box_size(tmp_path, single):
    """No BoxSize: the middle of the gas's extent, the same from the stars-only read."""
    p = tmp_path / "snapshot_003.hdf5"
    shutil.copy(single.paths[3], p)
    with h5py.File(p, "r+") as f:
        f["Header"].attrs["BoxSize"] = 0.0
        x = f["PartType0/Coordinates"][...].astype(np.float64)
    full = starforge.read_snapshot(p, engine="h5py")
    _assert_same_stars(starforge.read_stars(p), full)
    units = starforge.GizmoUnits.from_header(starforge.read_header(p))
    expected = 0.5 * (x.min(axis=0) + x.max(axis=0)) * units.length_pc
    np.testing.assert_allclose(full.center, expected, rtol=1e-15)


@pytest.mark.parametrize("engine", ["yt", "h5py"])
@pytest.mark.parametrize("star_source", ["particles", "amuse"])
def test_torch_read_stars_equals_full_read(torch_series, engine, star_source):
    s = SnapshotSeries.open(torch_series.directory, engine=engine, star_source=star_source)
    assert s.code == "torch"
    for i in range(len(s)):
        a, b = s.read_stars(i), s[i]
        _assert_same_stars(a, b)
        assert a.meta["star_source"] == star_source
    assert s.read_stars(0).stars.n == 0  # before the first star
    assert s.read_stars(2).stars.n > 0 and s.read_stars(2).sinks.n == 3


def test_torch_read_stars_reads_no_grid_data(torch_series, monkeypatch):
    """The stars-only read never touches the grid readers."""

    def boom(*args, **kwargs):
        raise AssertionError("grid data read")

    monkeypatch.setattr(flash_cells, "read_cells_h5py", boom)
    monkeypatch.setattr(flash_cells, "read_cells_yt", boom)
    snap = tf.read_stars(torch_series.paths[2])
    assert snap.stars.n > 0 and snap.gas.n == 0


def test_starforge_read_stars_reads_no_gas(single, monkeypatch):
    """Only PartType5 columns are read (the gas reader is never called)."""
    seen = []
    real = gadget_read.read_columns

    def spy(files, group, columns):
        seen.append(group)
        return real(files, group, columns)

    monkeypatch.setattr(gadget_read, "read_columns", spy)
    monkeypatch.setattr(starforge, "load_yt", lambda *a, **k: pytest.fail("yt loaded"))
    snap = starforge.read_stars(single.paths[4])
    assert snap.stars.n > 0 and set(seen) == {"PartType5"}


def test_series_read_stars_index_range(single):
    s = SnapshotSeries.open(single.directory)
    with pytest.raises(IndexError, match="out of range"):
        s.read_stars(6)
    _assert_same_stars(s.read_stars(-1), read_cached(single.paths[5]))
