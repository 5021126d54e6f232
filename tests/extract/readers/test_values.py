"""Value checks: every bad value is one SnapshotValueError naming the file and the dataset,
whether the reader or the extraction finds it, and the extraction leaves no table behind."""

import dataclasses
import pickle
import shutil

import h5py
import numpy as np
import pytest

from dcaf_extract.cli import main as cli_main
from dcaf_extract.formats import starforge
from dcaf_extract.pipeline import run_extraction
from dcaf_extract.snapshot import GasData, SnapshotError, SnapshotValueError, validation
from dcaf_extract.snapshot.series import SnapshotSeries

from .conftest import N_GAS

TABLES = ("benchmark.ecsv", "gas_table.ecsv", "retention.ecsv", "births.ecsv", "profiles.h5")


@pytest.fixture
def run_dir(tmp_path, single):
    """A copy of the whole session series (six snapshots), to damage."""
    d = tmp_path / "run"
    shutil.copytree(single.directory, d)
    return d


def _set(path, dataset, row, value):
    with h5py.File(path, "r+") as f:
        data = f[dataset][...]
        data[row] = value
        f[dataset][...] = data


def _replace(path, dataset, data):
    with h5py.File(path, "r+") as f:
        del f[dataset]
        f[dataset] = data


@pytest.mark.parametrize(
    ("dataset", "row", "value", "problem"),
    [
        ("PartType0/Masses", 7, -1.0, r"1 entry is zero or negative \(first at row 7\)"),
        ("PartType0/Masses", 9, 0.0, r"1 entry is zero or negative \(first at row 9\)"),
        ("PartType0/Density", 3, -2.0, r"1 entry is zero or negative \(first at row 3"),
        ("PartType0/SmoothingLength", 4, 0.0, r"1 entry is zero or negative \(first at row 4"),
        ("PartType0/Potential", 11, np.inf, r"1 entry is NaN or infinite \(first at row 11\)"),
        ("PartType5/Masses", 2, 0.0, r"1 entry is zero or negative \(first at row 2"),
        ("PartType5/BH_Mass", 2, -0.5, r"1 entry is negative \(first at row 2"),
        ("PartType5/ProtoStellarAge", 1, np.inf, r"1 entry is infinite \(first at row 1\)"),
    ],
)
def test_bad_values_name_file_and_dataset(run_dir, dataset, row, value, problem):
    p = run_dir / "snapshot_004.hdf5"
    _set(p, dataset, row, value)
    with pytest.raises(
        SnapshotValueError, match=rf"snapshot_004\.hdf5: {dataset}: {problem}"
    ) as e:
        starforge.read_snapshot(p)
    assert e.value.file == p and e.value.dataset == dataset


def test_negative_gas_mass_through_yt_is_named_too(run_dir):
    p = run_dir / "snapshot_002.hdf5"
    _set(p, "PartType0/Masses", 5, -3.0)
    with pytest.raises(SnapshotValueError, match=r"PartType0/Masses: 1 entry is zero or negative"):
        starforge.read_snapshot(p, engine="yt")


def test_wrong_shapes_and_dtypes_are_named_before_reading(run_dir):
    p = run_dir / "snapshot_003.hdf5"
    with h5py.File(p, "r") as f:
        coords = f["PartType0/Coordinates"][...]
        ids = f["PartType5/ParticleIDs"][...]
    _replace(p, "PartType0/Coordinates", coords[:, :2])
    with pytest.raises(
        SnapshotValueError,
        match=rf"snapshot_003\.hdf5: PartType0/Coordinates: shape \({N_GAS}, 2\), "
        rf"expected \({N_GAS}, 3\)",
    ):
        starforge.read_snapshot(p)
    _replace(p, "PartType0/Coordinates", coords)
    _replace(p, "PartType5/ParticleIDs", ids.astype(np.float64))
    with pytest.raises(
        SnapshotValueError, match=r"PartType5/ParticleIDs: dtype float64 is not integers"
    ):
        starforge.read_snapshot(p)
    _replace(p, "PartType5/ParticleIDs", ids.astype("S8"))
    with pytest.raises(SnapshotValueError, match=r"PartType5/ParticleIDs: dtype \|S8 is not"):
        starforge.read_stars(p)


def test_duplicate_star_ids(run_dir):
    p = run_dir / "snapshot_005.hdf5"
    with h5py.File(p, "r") as f:
        ids = f["PartType5/ParticleIDs"][...]
    ids[6] = ids[2]
    _replace(p, "PartType5/ParticleIDs", ids)
    with pytest.raises(
        SnapshotValueError,
        match=rf"snapshot_005\.hdf5: PartType5/ParticleIDs: id {ids[2]} appears 2 times "
        r"\(row 2 and row 6\)",
    ):
        starforge.read_snapshot(p)


def test_multi_file_names_the_file_and_its_own_row(tmp_path, multi):
    d = tmp_path / "snapdir_003"
    shutil.copytree(multi.paths[3], d)
    third = d / "snapshot_003.2.hdf5"
    _set(third, "PartType0/Density", 17, np.nan)
    with pytest.raises(
        SnapshotValueError,
        match=r"snapshot_003\.2\.hdf5: PartType0/Density: 1 entry is NaN or infinite "
        r"\(first at row 17\)",
    ) as e:
        starforge.read_snapshot(d)
    assert e.value.file == third


def test_mass_table_without_masses(run_dir):
    p = run_dir / "snapshot_001.hdf5"
    with h5py.File(p, "r+") as f:
        del f["PartType0/Masses"]
        table = f["Header"].attrs["MassTable"]
        table[0] = -1.0
        f["Header"].attrs["MassTable"] = table
    with pytest.raises(SnapshotValueError, match=r"snapshot_001\.hdf5: Header/MassTable: "):
        starforge.read_snapshot(p)


def test_error_survives_worker_processes():
    err = SnapshotValueError("/data/a.hdf5", "PartType0/Masses", "1 entry is zero or negative")
    back = pickle.loads(pickle.dumps(err))
    assert str(back) == str(err) == "/data/a.hdf5: PartType0/Masses: 1 entry is zero or negative"
    assert isinstance(back, SnapshotError) and back.dataset == "PartType0/Masses"


def _outputs(out):
    return (
        sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) if out.exists() else []
    )


def test_run_stops_on_a_bad_value_with_one_line_and_no_tables(run_dir, tmp_path, capsys):
    _set(run_dir / "snapshot_004.hdf5", "PartType0/Masses", 12, -1.0)
    out = tmp_path / "out"
    assert cli_main(["run", str(run_dir), "-o", str(out), "--quiet"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert err[0].startswith("dcaf-extract run: error: ")
    assert "snapshot_004.hdf5: PartType0/Masses: 1 entry is zero or negative" in err[0]
    assert _outputs(out) == []
    # the fix is picked up by a rerun (the cache keys on the files' size and mtime)
    _set(run_dir / "snapshot_004.hdf5", "PartType0/Masses", 12, 1e-3)
    assert cli_main(["run", str(run_dir), "-o", str(out), "--quiet"]) == 0
    assert set(TABLES) <= set(_outputs(out))


class _Tampered:
    """A series that hands the extraction snapshots no reader checked (meta emptied)."""

    def __init__(self, series, damage):
        self._series, self._damage = series, damage
        for name in ("paths", "times_myr", "t0_index", "code", "directory"):
            setattr(self, name, getattr(series, name))

    def __len__(self):
        return len(self._series)

    def __getitem__(self, i):
        snap = self._series[i]
        return self._damage(i, dataclasses.replace(snap, meta={}))

    def file_info(self):
        return self._series.file_info()


def test_extraction_checks_snapshots_no_reader_checked(single, tmp_path):
    series = SnapshotSeries.open(single.directory)

    def negative_mass(i, snap):
        if i != 3:
            return snap
        mass = snap.gas.mass.copy()
        mass[10] = -5.0
        return dataclasses.replace(snap, gas=dataclasses.replace(snap.gas, mass=mass))

    out = tmp_path / "out"
    with pytest.raises(
        SnapshotValueError,
        match=r"snapshot_003\.hdf5: gas mass: 1 entry is zero or negative \(first at row 10",
    ):
        run_extraction(_Tampered(series, negative_mass), out)
    assert _outputs(out) == []


def test_extraction_names_times_out_of_order(single, tmp_path):
    series = SnapshotSeries.open(single.directory)
    tampered = _Tampered(series, lambda i, s: s)
    tampered.times_myr = series.times_myr.copy()
    tampered.times_myr[4] = tampered.times_myr[2]
    out = tmp_path / "out"
    with pytest.raises(
        SnapshotValueError,
        match=r"snapshot_004\.hdf5: time: t = 3 Myr is before t = 5 Myr of .*snapshot_003",
    ):
        run_extraction(tampered, out)
    assert _outputs(out) == []


def test_analysis_errors_name_the_snapshot(single, tmp_path, monkeypatch):
    """An error of the per-snapshot fit is reported against the snapshot it came from."""
    import dcaf_extract.analysis.per_snapshot as snapshot_analysis

    real = snapshot_analysis.fit_retention_snapshot
    calls = []

    def fails_on_the_third(*args, **kwargs):
        calls.append(1)
        if len(calls) == 3:
            raise ValueError("the fit saw something it cannot use")
        return real(*args, **kwargs)

    monkeypatch.setattr(snapshot_analysis, "fit_retention_snapshot", fails_on_the_third)
    series = SnapshotSeries.open(single.directory)
    out = tmp_path / "out"
    with pytest.raises(
        SnapshotValueError,
        match=r"snapshot_00\d\.hdf5: PartType0/Coordinates, PartType0/Masses, PartType0/Density: "
        r"the fit saw something it cannot use",
    ):
        run_extraction(series, out)
    assert _outputs(out) == []


def test_profiles_have_one_dtype_per_dataset(single, tmp_path):
    """profiles.h5: the snapshot before the first star has float stellar masses too."""
    out = tmp_path / "out"
    result = run_extraction(SnapshotSeries.open(single.directory), out)
    with h5py.File(result.files["profiles"], "r") as f:
        groups = list(f["snapshots"].values())
        assert len(groups) == 6 and groups[0].attrs["time"] < 0  # before t0: no stars
        dtypes = {}
        for g in groups:
            for name, d in g.items():
                dtypes.setdefault(name, set()).add(d.dtype.str)
    assert all(len(v) == 1 for v in dtypes.values()), dtypes
    assert dtypes["stellar_mass"] == {"<f8"} and dtypes["stellar_count"] == {"<i8"}


def test_check_snapshot_rules():
    """The rules on a hand-made snapshot (no reader): each problem is found and named."""
    from dcaf_extract.snapshot import Snapshot, StarData

    n = 5
    gas = {"position": np.zeros((n, 3)), "mass": np.ones(n), "density": np.ones(n)}
    validation.check_gas(gas, path="x.npz")
    for key, value, problem in [
        ("mass", np.array([1, 1, np.nan, 1, 1.0]), "NaN or infinite"),
        ("density", -np.ones(n), "5 entries are zero or negative"),
        ("position", np.zeros((n, 2)), r"shape \(5, 2\), expected \(5, 3\)"),
        ("mass", np.array(["a"] * n), "dtype <U1 is not numbers"),
        ("smoothing_length", np.zeros(n), "zero or negative"),
    ]:
        with pytest.raises(SnapshotValueError, match=rf"x\.npz: gas {key}: .*{problem}"):
            validation.check_gas({**gas, key: value}, path="x.npz")
    stars = StarData(
        id=np.array([3, 4]),
        position=np.zeros((2, 3)),
        velocity=np.zeros((2, 3)),
        mass=np.ones(2),
        formation_time=np.array([np.nan, 1.0]),  # NaN: unknown, allowed
    )
    snap = Snapshot(
        path="y.npz",
        code="x",
        time=0.0,
        gas=GasData(**gas),
        stars=stars,
        center=np.zeros(3),
        sinks=dataclasses.replace(stars, id=np.array([5, 3])),
    )
    with pytest.raises(SnapshotValueError, match=r"id 3 is both a star and a sink"):
        validation.check_snapshot(snap)
    ok = dataclasses.replace(snap, sinks=None, meta={})
    validation.check_snapshot(ok)
    assert ok.meta["checked"]
