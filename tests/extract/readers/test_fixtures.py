"""The committed STARFORGE fixtures (tests/fixtures): fixed bytes against their truth files,
and series membership on copies of them."""

import json
import os
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest

from dcaf_extract.cli import main as cli_main
from dcaf_extract.formats import gadget, starforge
from dcaf_extract.snapshot import SnapshotError
from dcaf_extract.snapshot.series import SnapshotSeries

FIXTURES = Path(__file__).resolve().parents[2] / "fixtures"
SINGLE = FIXTURES / "starforge_single"
MULTI = FIXTURES / "starforge_multi"


def _truth(directory):
    return json.loads((directory / "dcaf_synthetic.json").read_text())


@pytest.mark.parametrize("directory", [SINGLE, MULTI], ids=["single", "multi"])
def test_fixture_reads_as_its_truth(directory):
    """Times, counts, masses and every star's first appearance, from gzip-compressed files."""
    truth = _truth(directory)
    b = truth["births"]
    t_birth = np.asarray(b["t_birth_myr"])
    ids = np.asarray(b["id"])
    center = np.asarray(truth["center_pc"])
    s = SnapshotSeries.open(directory)
    np.testing.assert_allclose(s.times_myr, truth["times_myr"], rtol=1e-12, atol=1e-12)
    assert s.t0_myr == pytest.approx(truth["t0_myr"], abs=1e-12)
    seen = set()
    for i, snap in enumerate(s):
        assert snap.gas.n == truth["n_gas"]
        assert snap.gas.mass.sum() == pytest.approx(truth["gas_model"]["M0"], rel=1e-5)
        born = t_birth <= snap.time + 1e-9
        np.testing.assert_array_equal(np.sort(snap.stars.id), np.sort(ids[born]))
        new = ~np.isin(snap.stars.id, list(seen))
        k = np.searchsorted(ids, snap.stars.id[new])
        np.testing.assert_allclose(
            snap.stars.position[new] - center, np.asarray(b["position_pc"])[k], atol=1e-4
        )
        np.testing.assert_allclose(
            snap.stars.velocity[new], np.asarray(b["velocity_kms"])[k], rtol=1e-6, atol=1e-6
        )
        seen.update(snap.stars.id.tolist())
        assert snap.meta["checked"] and i == s.paths.index(snap.path)
    first = next(directory.rglob("*.hdf5"))
    with h5py.File(first, "r") as f:
        assert f["PartType0/Coordinates"].compression == "gzip"  # what the fixture tests


def test_fixture_engines_agree(tmp_path):
    path = SINGLE / "snapshot_003.hdf5"
    a = starforge.read_snapshot(path)
    b = starforge.read_snapshot(path, engine="yt", index_dir=tmp_path)
    for name in ("position", "mass", "density", "potential"):
        np.testing.assert_allclose(getattr(a.gas, name), getattr(b.gas, name), rtol=1e-14)
    assert not list(SINGLE.glob("*.ewah"))  # the fixture directory stays as committed


def test_info_on_the_fixture(capsys):
    assert cli_main(["info", str(MULTI), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["code"] == "starforge" and out["n_snapshots"] == 4 and out["t0_index"] == 1
    assert out["ignored"] == [
        {"path": str(MULTI / "dcaf_synthetic.json"), "reason": "not an HDF5 file"}
    ]
    assert out["notes"] == []


@pytest.fixture
def run_dir(tmp_path):
    d = tmp_path / "run"
    shutil.copytree(SINGLE, d)
    return d


def test_foreign_files_are_ignored_and_listed(run_dir, capsys):
    (run_dir / "energy.txt").write_text("0 1 2\n")
    (run_dir / "snapshot_000.hdf5.ewah").write_bytes(b"\0" * 16)
    with h5py.File(run_dir / "fof_subhalo_tab_003.hdf5", "w") as f:
        f.create_group("Header").attrs["Time"] = 1.0
        f.create_group("Group")
    (run_dir / "snapdir_extra").mkdir()
    s = SnapshotSeries.open(run_dir)
    assert len(s) == 5
    reasons = {ig.path.name: ig.reason for ig in s.ignored}
    assert reasons["energy.txt"] == "not an HDF5 file"
    assert reasons["snapshot_000.hdf5.ewah"] == "yt index or temporary file"
    assert "halo catalogue" in reasons["fof_subhalo_tab_003.hdf5"]
    assert reasons["snapdir_extra"] == "directory without GIZMO snapshot files"
    assert cli_main(["info", str(run_dir)]) == 0
    text = capsys.readouterr().out
    assert "ignored 5 entries not named like the snapshots: 2 not an HDF5 file" in text
    assert text.count("snapshot_00") == 5 + 1  # the five rows and the .ewah example


@pytest.mark.parametrize(
    ("make", "problem"),
    [
        (lambda p: p.write_bytes(b""), r"empty file \(0 bytes\)"),
        (lambda p: p.write_text("not particles\n"), "not an HDF5 file"),
        (
            lambda p: h5py.File(p, "w").close(),
            "HDF5 file without a GIZMO 'Header' group",
        ),
        (lambda p: os.symlink(p.with_name("gone.hdf5"), p), "dangling symbolic link to .*gone"),
    ],
    ids=["empty", "text", "other-hdf5", "dangling-link"],
)
def test_a_member_that_cannot_be_read_stops_the_series(run_dir, make, problem):
    """Named like the snapshots (snapshot_NNN.hdf5): never left out in silence."""
    bad = run_dir / "snapshot_007.hdf5"
    make(bad)
    with pytest.raises(
        SnapshotError,
        match=rf"snapshot_007\.hdf5: {problem}.*named like the starforge snapshots",
    ):
        SnapshotSeries.open(run_dir)
    assert cli_main(["info", str(run_dir)]) == 1


def test_a_damaged_member_among_the_others(run_dir):
    """snapshot_004.hdf5 loses its Header: the series stops on it, naming the file."""
    with h5py.File(run_dir / "snapshot_004.hdf5", "r+") as f:
        del f["Header"]
    with pytest.raises(SnapshotError, match=r"snapshot_004\.hdf5: HDF5 file without a GIZMO"):
        SnapshotSeries.open(run_dir)


def test_an_arepo_snapshot_among_them_is_another_code(run_dir):
    with h5py.File(run_dir / "snap_000.hdf5", "w") as f:
        f.create_group("Header").attrs["Time"] = 0.0
        f.create_group("Config").attrs["VORONOI"] = 1
    with pytest.raises(
        SnapshotError,
        match=r"more than one code in one directory \(starforge: snapshot_000\.hdf5; "
        r"yt: snap_000\.hdf5\)",
    ):
        SnapshotSeries.open(run_dir)
    alone = run_dir.parent / "arepo"
    alone.mkdir()
    shutil.move(run_dir / "snap_000.hdf5", alone / "snap_000.hdf5")
    with pytest.raises(
        SnapshotError, match=r"no snapshots found .*snap_000\.hdf5 \(an AREPO or GADGET-4 "
    ):
        SnapshotSeries.open(alone)


def test_header_variants_read_the_same(run_dir):
    """Headers without NumFilesPerSnapshot or NumPart_Total, and units in a Units group
    spelled as GADGET writes them, give the same snapshot."""
    path = run_dir / "snapshot_003.hdf5"
    ref = starforge.read_snapshot(path)
    with h5py.File(path, "r+") as f:
        h = f["Header"].attrs
        units = {k: h[k] for k in ("UnitLength_In_CGS", "UnitMass_In_CGS", "UnitVelocity_In_CGS")}
        for k in (*units, "NumFilesPerSnapshot", "NumPart_Total", "NumPart_Total_HighWord"):
            if k in h:
                del h[k]
        g = f.create_group("Units")
        for k, other in zip(units, gadget.UNIT_ALIASES, strict=True):
            g.attrs[other] = units[k]
    snap = starforge.read_snapshot(path)
    assert starforge.read_n_stars(path) == ref.stars.n
    assert snap.time == ref.time
    for name in ("position", "mass", "density", "potential"):
        np.testing.assert_array_equal(getattr(snap.gas, name), getattr(ref.gas, name))
    np.testing.assert_array_equal(snap.stars.mass, ref.stars.mass)
    assert SnapshotSeries.open(run_dir).n_stars(3) == ref.stars.n


def test_star_masses_from_the_mass_table(run_dir):
    path = run_dir / "snapshot_002.hdf5"
    with h5py.File(path, "r+") as f:
        for name in ("BH_Mass", "Masses"):
            del f["PartType5"][name]
        table = f["Header"].attrs["MassTable"]
        table[5] = 0.25
        f["Header"].attrs["MassTable"] = table
    snap = starforge.read_snapshot(path)
    units = starforge.GizmoUnits.from_header(starforge.read_header(path))
    np.testing.assert_allclose(snap.stars.mass, 0.25 * units.mass_msun, rtol=1e-15)
    q = starforge.read_summary(path)
    assert q["star_mass_msun"] == pytest.approx(snap.stars.mass.sum(), rel=1e-12)
