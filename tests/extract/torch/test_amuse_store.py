"""AMUSE store v2 star files: our h5py writer/reader against AMUSE's own io (no workers)."""

import numpy as np
import pytest

from dcaf_extract.formats.amuse_store import read_stars, unit_to_si, write_stars
from dcaf_extract.snapshot import SnapshotError, StarData


@pytest.fixture
def stars(rng):
    n = 25
    return StarData(
        id=rng.permutation(1000)[:n].astype(np.int64),
        position=rng.normal(0.0, 2.0, (n, 3)),
        velocity=rng.normal(0.0, 3.0, (n, 3)),
        mass=rng.uniform(0.08, 50.0, n),
        formation_time=np.full(n, np.nan),
    )


def test_unit_strings():
    f, d = unit_to_si(
        "((1000.0 * system.get('S.I.').base('length')) * (system.get('S.I.').base('time')**-1))"
    )
    assert f == 1000.0 and d == {"length": 1, "time": -1}
    assert unit_to_si("none") == (1.0, {})
    with pytest.raises(ValueError, match="not an AMUSE unit"):
        unit_to_si("__import__('os').system('true')")


def test_round_trip(tmp_path, stars):
    path = write_stars(tmp_path / "stars0003.amuse", stars, time_myr=2.5)
    got, time = read_stars(path)
    assert time == 2.5
    np.testing.assert_array_equal(got.id, stars.id)
    for name in ("position", "velocity", "mass"):
        np.testing.assert_array_equal(getattr(got, name), getattr(stars, name))


def test_amuse_reads_our_file(tmp_path, stars):
    from amuse.io import read_set_from_file
    from amuse.units import units

    path = write_stars(tmp_path / "stars0003.amuse", stars, time_myr=2.5)
    p = read_set_from_file(str(path), "amuse", close_file=True)
    np.testing.assert_array_equal(p.tag, stars.id)
    np.testing.assert_allclose(p.mass.value_in(units.MSun), stars.mass, rtol=1e-15)
    # AMUSE writes its parsec with 12 digits (3.08567758128e16 m), so its own round trip
    # of a length is good to 5e-13
    np.testing.assert_allclose(p.y.value_in(units.parsec), stars.position[:, 1], rtol=1e-12)
    np.testing.assert_allclose(p.vz.value_in(units.kms), stars.velocity[:, 2], rtol=1e-15)


def test_we_read_amuses_file(tmp_path, stars):
    from amuse.datamodel import Particles
    from amuse.io import write_set_to_file
    from amuse.units import units

    p = Particles(stars.n)
    p.mass = stars.mass | units.MSun
    p.x, p.y, p.z = (stars.position[:, i] | units.parsec for i in range(3))
    p.vx, p.vy, p.vz = (stars.velocity[:, i] | units.kms for i in range(3))
    p.tag = stars.id
    path = tmp_path / "stars0007.amuse"
    write_set_to_file(p, str(path), "amuse", overwrite_file=True, timestamp=1.5 | units.Myr)
    got, time = read_stars(path)
    assert time == pytest.approx(1.5, rel=1e-12)
    np.testing.assert_array_equal(got.id, stars.id)
    # AMUSE's MSun (1.98892e30 kg) is read as 1 Msun: the unit the writer meant
    np.testing.assert_allclose(got.mass, stars.mass, rtol=1e-15)
    np.testing.assert_allclose(got.position, stars.position, rtol=1e-15)
    np.testing.assert_allclose(got.velocity, stars.velocity, rtol=1e-15)


def test_other_units_convert_through_si(tmp_path, stars):
    from amuse.datamodel import Particles
    from amuse.io import write_set_to_file
    from amuse.units import units

    p = Particles(stars.n)
    p.mass = (stars.mass * 1.988409870698051e30) | units.kg
    p.x, p.y, p.z = (stars.position[:, i] * 3.085677581491367e13 | units.km for i in range(3))
    p.vx, p.vy, p.vz = (stars.velocity[:, i] * 1e5 | units.cm / units.s for i in range(3))
    path = tmp_path / "stars0008.amuse"
    write_set_to_file(p, str(path), "amuse", overwrite_file=True)
    got, time = read_stars(path)
    assert time is None
    np.testing.assert_allclose(got.mass, stars.mass, rtol=1e-14)
    np.testing.assert_allclose(got.position, stars.position, rtol=1e-14)
    np.testing.assert_allclose(got.velocity, stars.velocity, rtol=1e-14)


def test_bad_files(tmp_path):
    bad = tmp_path / "stars0001.amuse"
    bad.write_text("not hdf5")
    with pytest.raises(SnapshotError, match=r"stars0001\.amuse"):
        read_stars(bad)
    import h5py

    other = tmp_path / "stars0002.amuse"
    with h5py.File(other, "w") as f:
        f.create_group("Header")
    with pytest.raises(SnapshotError, match=r"stars0002\.amuse: not an AMUSE HDF5 store"):
        read_stars(other)
