"""GIZMO snapshots written by hand with h5py, as GIZMO's io.c writes them (not by
D-CAF's synthetic writer): Header variants a real run may have, and multi-file snapshots
whose files disagree. Every problem is one error naming the file; nothing is dropped."""

import h5py
import numpy as np
import pytest

from dcaf_extract.cli import main as cli_main
from dcaf_extract.formats import starforge
from dcaf_extract.snapshot import SnapshotError
from dcaf_extract.snapshot.series import SnapshotSeries

N_GAS = 64
PC_CM, MSUN_G = 3.085678e18, 1.989e33


def header(f, t, counts, *, nfiles=1):
    """A GIZMO 2022 Header: int32 ThisFile, uint32 Total and HighWord, scalar Time."""
    h = f.create_group("Header")
    h.attrs["NumPart_ThisFile"] = np.asarray(counts, dtype=np.int32)
    h.attrs["NumPart_Total"] = np.asarray(counts, dtype=np.uint32)
    h.attrs["NumPart_Total_HighWord"] = np.zeros(6, dtype=np.uint32)
    h.attrs["MassTable"] = np.zeros(6)
    h.attrs["Time"] = np.float64(t)
    h.attrs["BoxSize"] = 10.0
    h.attrs["NumFilesPerSnapshot"] = np.int32(nfiles)
    h.attrs["ComovingIntegrationOn"] = np.int32(0)
    h.attrs["HubbleParam"] = 1.0
    h.attrs["GIZMO_version"] = np.int32(2022)
    h.attrs["UnitLength_In_CGS"] = PC_CM
    h.attrs["UnitMass_In_CGS"] = MSUN_G
    h.attrs["UnitVelocity_In_CGS"] = 100.0
    return h


def particles(f, group, rows, seed, *, star=False, first_id=0):
    rng = np.random.default_rng(seed)
    g = f.create_group(group)
    g["Coordinates"] = rng.uniform(4, 6, (rows, 3)).astype(np.float32)
    g["Velocities"] = rng.normal(0, 100, (rows, 3)).astype(np.float32)
    g["ParticleIDs"] = np.arange(rows, dtype=np.uint32) + first_id + (10**6 if star else 1)
    g["Masses"] = np.full(rows, 0.5, np.float32)
    if star:
        g["BH_Mass"] = np.full(rows, 0.5, np.float32)
        g["ProtoStellarAge"] = np.zeros(rows, np.float32)
    else:
        g["Density"] = np.ones(rows, np.float32)
        g["SmoothingLength"] = np.full(rows, 0.1, np.float32)
    return g


def write_single(path, t, n_star, seed=0):
    with h5py.File(path, "w") as f:
        header(f, t, [N_GAS, 0, 0, 0, 0, n_star])
        particles(f, "PartType0", N_GAS, seed)
        if n_star:
            particles(f, "PartType5", n_star, seed + 1, star=True)


def write_snapdir(directory, num, t, n_star, nfiles=2):
    """snapdir_NNN/snapshot_NNN.K.hdf5, the particles split over the files."""
    d = directory / f"snapdir_{num:03d}"
    d.mkdir(parents=True)
    total = [N_GAS, 0, 0, 0, 0, n_star]
    for k in range(nfiles):
        gas = N_GAS // nfiles
        stars = n_star // nfiles + (n_star % nfiles if k == nfiles - 1 else 0)
        with h5py.File(d / f"snapshot_{num:03d}.{k}.hdf5", "w") as f:
            h = header(f, t, [gas, 0, 0, 0, 0, stars], nfiles=nfiles)
            h.attrs["NumPart_Total"] = np.asarray(total, dtype=np.uint32)
            particles(f, "PartType0", gas, 10 * num + k, first_id=k * gas)
            if stars:
                first = k * (n_star // nfiles)
                particles(f, "PartType5", stars, 10 * num + k + 5, star=True, first_id=first)
    return d


@pytest.fixture
def snapdirs(tmp_path):
    d = tmp_path / "run"
    for num in range(3):
        write_snapdir(d, num, 0.001 * num, 4 * num)
    return d


def test_hand_written_snapdirs_read(snapdirs):
    s = SnapshotSeries.open(snapdirs)
    assert len(s) == 3 and s.t0_index == 1
    assert [s.n_stars(i) for i in range(3)] == [0, 4, 8]
    snap = s[2]
    assert snap.gas.n == N_GAS and snap.stars.n == 8


def test_a_file_of_another_snapshot_in_a_snapdir_is_named(snapdirs):
    """snapshot_002.1.hdf5 replaced by the .1 file of another snapshot: read before, the
    particles of two times were mixed in silence."""
    other = snapdirs.parent / "other"
    write_snapdir(other, 2, 0.005, 8)
    (snapdirs / "snapdir_002" / "snapshot_002.1.hdf5").write_bytes(
        (other / "snapdir_002" / "snapshot_002.1.hdf5").read_bytes()
    )
    with pytest.raises(
        SnapshotError,
        match=r"snapshot_002\.1\.hdf5: Header Time = 0\.005, but snapshot_002\.0\.hdf5 of the "
        r"same snapshot says 0\.002: a file of another snapshot",
    ):
        starforge.read_snapshot(snapdirs / "snapdir_002")
    assert cli_main(["info", str(snapdirs)]) == 1


def test_a_part_file_beyond_num_files_is_an_error(snapdirs, capsys):
    """snapshot_001.2.hdf5 beside a two-file snapshot: its particles would be left out."""
    d = snapdirs / "snapdir_001"
    (d / "snapshot_001.2.hdf5").write_bytes((d / "snapshot_001.1.hdf5").read_bytes())
    assert cli_main(["info", str(snapdirs)]) == 1
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert "snapdir_001: NumFilesPerSnapshot = 2, but snapshot_001.2.hdf5 is there too" in err


def test_num_part_total_that_disagrees_with_the_files(snapdirs):
    """The Header's total (what t0 is found with) against the files' own counts."""
    for k in (0, 1):
        with h5py.File(snapdirs / "snapdir_002" / f"snapshot_002.{k}.hdf5", "r+") as f:
            total = f["Header"].attrs["NumPart_Total"].copy()
            total[5] += 3
            f["Header"].attrs["NumPart_Total"] = total
    with pytest.raises(
        SnapshotError,
        match=r"snapshot_002\.0\.hdf5: Header/NumPart_Total: 11 PartType5 particles, but its "
        r"2 files hold 8",
    ):
        starforge.read_summary(snapdirs / "snapdir_002")


def test_stars_the_header_does_not_count_are_not_dropped(tmp_path):
    """PartType5 holds 3 rows but NumPart_ThisFile[5] (and the total) say 0: before, the
    stars were left out and info showed N_star 0 beside their mass."""
    path = tmp_path / "snapshot_000.hdf5"
    write_single(path, 0.001, 3)
    with h5py.File(path, "r+") as f:
        for key in ("NumPart_ThisFile", "NumPart_Total"):
            counts = f["Header"].attrs[key].copy()
            counts[5] = 0
            f["Header"].attrs[key] = counts
    with pytest.raises(SnapshotError, match=r"snapshot_000\.hdf5: PartType5/\w+: 3 entries, the "):
        starforge.read_snapshot(path)
    with pytest.raises(SnapshotError, match="NumPart_ThisFile"):
        starforge.read_summary(path)


def test_header_total_high_word_and_int64_counts(tmp_path):
    """int64 count arrays (as some converters write them) and a zero HighWord read the same."""
    path = tmp_path / "snapshot_000.hdf5"
    write_single(path, 0.001, 3)
    ref = starforge.read_snapshot(path)
    with h5py.File(path, "r+") as f:
        h = f["Header"].attrs
        h["NumPart_ThisFile"] = h["NumPart_ThisFile"].astype(np.int64)
        h["NumPart_Total"] = h["NumPart_Total"].astype(np.int64)
        h["NumPart_Total_HighWord"] = np.zeros(6, np.int64)
        h["Time"] = np.array([0.001])  # a 1-element array rather than a scalar
    snap = starforge.read_snapshot(path)
    assert snap.time == ref.time and snap.stars.n == 3
    np.testing.assert_array_equal(snap.gas.position, ref.gas.position)


@pytest.mark.parametrize(
    "link",
    [h5py.SoftLink("/nowhere"), h5py.ExternalLink("gone.hdf5", "/PartType0/Density")],
    ids=["soft", "external"],
)
def test_a_dangling_link_in_a_particle_group_is_named(tmp_path, capsys, link):
    """Before: a KeyError traceback from h5py."""
    path = tmp_path / "snapshot_000.hdf5"
    write_single(path, 0.001, 3)
    with h5py.File(path, "r+") as f:
        del f["PartType0/Density"]
        f["PartType0/Density"] = link
    with pytest.raises(SnapshotError, match=r"PartType0/Density cannot be opened \(a dangling"):
        starforge.read_snapshot(path)
    assert cli_main(["info", str(tmp_path)]) == 1
    assert "snapshot_000.hdf5: PartType0/Density cannot be opened" in capsys.readouterr().err


def test_the_wrong_code_says_which_code_the_directory_holds(snapdirs, capsys):
    """Before: 'no torch snapshots found', and nothing on what is there."""
    assert cli_main(["info", str(snapdirs), "--code", "torch"]) == 1
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err == (
        f"dcaf-extract info: error: {snapdirs}: no torch snapshots found; it holds starforge "
        "snapshots (snapdir_000, ...): give --code starforge or leave --code out (code=None "
        "in Python) to detect the format"
    )


def test_a_snapshot_file_given_for_the_directory(tmp_path, capsys):
    path = tmp_path / "snapshot_000.hdf5"
    write_single(path, 0.001, 3)
    assert cli_main(["info", str(path)]) == 1
    assert capsys.readouterr().err == (
        f"dcaf-extract info: error: {path}: not a directory; give the directory of the series "
        f"(a snapshot alone is not a series): {tmp_path}\n"
    )


def test_snapshots_named_two_ways_are_read_as_one_run_and_info_says_so(snapdirs, capsys):
    """Names do not decide the series, but two runs copied into one directory would be
    interleaved by time in silence: info and run say how the files are named."""
    write_single(snapdirs / "snap_010.hdf5", 0.01, 8)
    write_single(snapdirs / "snapshot_011.hdf5", 0.011, 8)
    write_single(snapdirs / "snapshot_012.hdf5", 0.012, 8)
    s = SnapshotSeries.open(snapdirs)
    assert len(s) == 6
    (note,) = s.notes
    assert note.startswith(
        "GIZMO snapshot files named in 2 ways (2 like snapshot_011.hdf5; 1 like "
        "snap_010.hdf5) are read as one run, in time order"
    )
    assert cli_main(["info", str(snapdirs)]) == 0
    assert capsys.readouterr().out.count(f"note: {note}") == 1


@pytest.mark.parametrize(
    ("field", "problem"),
    [
        ("Masses", r"the stars' mass is PartType5/BH_Mass here, PartType5/Masses in "),
        ("BH_Mass", r"the stars' protostellar mass is in no field here, PartType5/BH_Mass in "),
        ("ProtoStellarAge", r"the stars' formation time is in no field here, PartType5/Proto"),
    ],
)
def test_the_files_of_a_snapshot_disagree_on_the_star_fields(snapdirs, field, problem):
    """Before: a misleading 'snapshot_002.0.hdf5: PartType5/BH_Mass: shape (4,), expected
    (8,)' from run, and info summed the masses of two fields."""
    with h5py.File(snapdirs / "snapdir_002" / "snapshot_002.1.hdf5", "r+") as f:
        del f["PartType5"][field]
    with pytest.raises(SnapshotError, match=rf"snapshot_002\.1\.hdf5: {problem}"):
        starforge.read_summary(snapdirs / "snapdir_002")


@pytest.mark.parametrize("field", ["Potential", "SmoothingLength"])
def test_the_files_of_a_snapshot_disagree_on_an_optional_gas_field(snapdirs, field):
    """Before: the field was dropped for the whole snapshot without a word (the profiles'
    potential of that snapshot missing, the others' present)."""
    d = snapdirs / "snapdir_002"
    with h5py.File(d / "snapshot_002.0.hdf5", "r+") as f:
        if field not in f["PartType0"]:
            f["PartType0"][field] = np.zeros(N_GAS // 2, np.float32)
    with h5py.File(d / "snapshot_002.1.hdf5", "r+") as f:
        if field in f["PartType0"]:
            del f["PartType0"][field]
    with pytest.raises(
        SnapshotError,
        match=rf"snapshot_002\.1\.hdf5: PartType0/{field} missing, but .*snapshot_002\.0\.hdf5 "
        "of the same snapshot has it",
    ):
        starforge.read_snapshot(d)
    # present in every file or in none: read
    with h5py.File(d / "snapshot_002.0.hdf5", "r+") as f:
        del f["PartType0"][field]
    assert starforge.read_snapshot(d).gas.n == N_GAS
