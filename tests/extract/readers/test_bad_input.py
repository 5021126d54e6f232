"""Bad input: each case gives one SnapshotError naming the file and the problem."""

import re
import shutil

import h5py
import numpy as np
import pytest

from dcaf_extract.cli import main as cli_main
from dcaf_extract.formats import starforge
from dcaf_extract.snapshot import SnapshotError, SnapshotValueError
from dcaf_extract.snapshot.series import SnapshotSeries


@pytest.fixture
def snapdir(tmp_path, single):
    """A copy of three snapshots of the session series, to damage."""
    d = tmp_path / "run"
    d.mkdir()
    for p in single.paths[:3]:
        shutil.copy(p, d / p.name)
    return d


def test_empty_directory(tmp_path):
    with pytest.raises(SnapshotError, match=rf"{tmp_path}: no snapshots found"):
        SnapshotSeries.open(tmp_path)


def test_missing_directory(tmp_path):
    with pytest.raises(SnapshotError, match="not a directory"):
        SnapshotSeries.open(tmp_path / "nope")


def test_empty_file(snapdir):
    (snapdir / "snapshot_003.hdf5").write_bytes(b"")
    with pytest.raises(SnapshotError, match=r"snapshot_003\.hdf5: empty file"):
        SnapshotSeries.open(snapdir)


def test_truncated_file(snapdir):
    p = snapdir / "snapshot_002.hdf5"
    data = p.read_bytes()
    p.write_bytes(data[: len(data) // 2])
    with pytest.raises(SnapshotError, match=r"snapshot_002\.hdf5: truncated or corrupt HDF5"):
        SnapshotSeries.open(snapdir)
    with pytest.raises(SnapshotError, match=r"snapshot_002\.hdf5: truncated or corrupt"):
        starforge.read_snapshot(p)


def test_not_hdf5(snapdir):
    (snapdir / "snapshot_009.hdf5").write_text("these are not the particles you want\n")
    with pytest.raises(SnapshotError, match=r"snapshot_009\.hdf5: not an HDF5 file"):
        SnapshotSeries.open(snapdir)


def test_hdf5_of_another_code(tmp_path):
    p = tmp_path / "other.h5"
    with h5py.File(p, "w") as f:
        f["data"] = np.arange(3)
    with pytest.raises(SnapshotError, match=r"no snapshots found.*other\.h5 \(HDF5 file without"):
        SnapshotSeries.open(tmp_path)
    with pytest.raises(SnapshotError, match=r"other\.h5: HDF5 file without a GIZMO 'Header'"):
        starforge.read_snapshot(p)


@pytest.mark.parametrize(
    ("damage", "message"),
    [
        (lambda f: f.__delitem__("PartType0"), r"no PartType0 group"),
        (lambda f: f["PartType0"].__delitem__("Density"), r"PartType0/Density missing"),
        (lambda f: f["PartType5"].__delitem__("ParticleIDs"), r"PartType5/ParticleIDs missing"),
        (lambda f: f["Header"].attrs.__delitem__("Time"), r"GIZMO Header lacks Time"),
    ],
    ids=["no-gas-group", "no-density", "no-star-ids", "no-time"],
)
def test_missing_group_or_field(snapdir, damage, message):
    p = snapdir / "snapshot_002.hdf5"
    with h5py.File(p, "r+") as f:
        damage(f)
    with pytest.raises(SnapshotError, match=rf"snapshot_002\.hdf5: .*{message}"):
        starforge.read_snapshot(p)


def test_count_disagrees_with_header(snapdir):
    p = snapdir / "snapshot_001.hdf5"
    with h5py.File(p, "r+") as f:
        m = f["PartType0/Masses"][...]
        del f["PartType0/Masses"]
        f["PartType0/Masses"] = m[:-5]
    with pytest.raises(
        SnapshotError, match=r"snapshot_001\.hdf5: PartType0/Masses: 2995 entries, the Header"
    ):
        starforge.read_snapshot(p)


@pytest.mark.parametrize(
    ("group", "engine"), [("PartType0", "yt"), ("PartType5", "yt"), ("PartType0", "h5py")]
)
def test_nan_coordinates(snapdir, group, engine):
    p = snapdir / "snapshot_002.hdf5"
    with h5py.File(p, "r+") as f:
        f[f"{group}/Coordinates"][3, 1] = np.nan
    with pytest.raises(
        SnapshotError,
        match=rf"snapshot_002\.hdf5: {group}/Coordinates: 1 entry is NaN or infinite "
        r"\(first at row 3\)",
    ):
        starforge.read_snapshot(p, engine=engine)


@pytest.mark.parametrize("engine", ["h5py", "yt"])
@pytest.mark.parametrize(
    "field",
    ["PartType0/Density", "PartType0/Potential", "PartType5/BH_Mass", "PartType5/Velocities"],
)
def test_nan_in_any_field_read_is_named(snapdir, field, engine):
    """A NaN anywhere the analysis looks fails the read (it would poison the percentiles)."""
    p = snapdir / "snapshot_002.hdf5"
    with h5py.File(p, "r+") as f:
        values = f[field][...]
        values.flat[4] = np.nan
        f[field][...] = values
    with pytest.raises(
        SnapshotError, match=rf"snapshot_002\.hdf5: {field}: 1 entry is NaN or infinite"
    ):
        starforge.read_snapshot(p, engine=engine)


def test_nan_gas_velocity_only_matters_when_read(snapdir):
    p = snapdir / "snapshot_002.hdf5"
    with h5py.File(p, "r+") as f:
        f["PartType0/Velocities"][2, 0] = np.inf
    snap = starforge.read_snapshot(p, gas_fields=("potential",))  # what the extraction reads
    assert snap.gas.velocity is None and np.all(np.isfinite(snap.gas.density))
    with pytest.raises(
        SnapshotError,
        match=r"snapshot_002\.hdf5: PartType0/Velocities: 1 entry is NaN or infinite "
        r"\(first at row 2\)",
    ):
        starforge.read_snapshot(p)


def test_two_snapshots_at_the_same_time(snapdir):
    """Two states at one time: an error naming both (the same state twice is dropped:
    tests/extract/readers/test_series_duplicates.py)."""
    copy = snapdir / "snapshot_001_copy.hdf5"
    shutil.copy(snapdir / "snapshot_001.hdf5", copy)
    with h5py.File(copy, "r+") as f, h5py.File(snapdir / "snapshot_002.hdf5", "r") as other:
        del f["PartType0"]
        other.copy("PartType0", f)
    with pytest.raises(SnapshotValueError, match=r"Header/Time: t = 1 Myr, the same time as") as e:
        SnapshotSeries.open(snapdir)
    assert {e.value.file.name, *re.findall(r"snapshot_001\S*hdf5", e.value.problem)} == {
        "snapshot_001.hdf5",
        "snapshot_001_copy.hdf5",
    }


def test_two_codes_mixed(snapdir):
    """A FLASH-like file (root 'bounding box' dataset) beside GIZMO snapshots."""
    with h5py.File(snapdir / "torch_hdf5_plt_cnt_0000", "w") as f:
        f["bounding box"] = np.zeros((1, 3, 2))
    with pytest.raises(
        SnapshotError,
        match=r"snapshots of more than one code in one directory \(starforge: "
        r"snapshot_000\.hdf5; torch: torch_hdf5_plt_cnt_0000\)",
    ):
        SnapshotSeries.open(snapdir)


def test_multi_file_snapshot_missing_a_file(tmp_path, multi):
    d = tmp_path / "run"
    for k in (1, 2):
        shutil.copytree(multi.paths[k], d / f"snapdir_00{k}")
    (d / "snapdir_002" / "snapshot_002.1.hdf5").unlink()
    with pytest.raises(
        SnapshotError,
        match=r"snapdir_002: multi-file snapshot of 3 files is missing snapshot_002\.1\.hdf5; "
        r"it is named like the starforge snapshots",
    ):
        SnapshotSeries.open(d)
    shutil.rmtree(d / "snapdir_001")  # the only one, broken: no series, but still named
    with pytest.raises(
        SnapshotError,
        match=r"no snapshots found .*not snapshots: snapdir_002 \(multi-file snapshot of 3 "
        r"files is missing snapshot_002\.1\.hdf5\)",
    ):
        SnapshotSeries.open(d)


def test_no_star_in_any_snapshot(tmp_path, single):
    shutil.copy(single.paths[0], tmp_path / "a.hdf5")
    s = SnapshotSeries.open(tmp_path)
    with pytest.raises(SnapshotError, match="none of the 1 snapshots holds a star"):
        _ = s.t0_index


def test_cli_prints_one_line(tmp_path, capsys):
    (tmp_path / "bad.hdf5").write_bytes(b"\x00" * 10)
    assert cli_main(["info", str(tmp_path)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert err[0].startswith("dcaf-extract info: error: ")
    assert "bad.hdf5 (not an HDF5 file)" in err[0]
