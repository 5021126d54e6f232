"""FLASH 4 plot and particle files written by hand with h5py (not by D-CAF's writer):
the names padded with spaces as FLASH pads them, one leaf block, and the variants a
real run may have. Every problem is one error naming the file."""

from pathlib import Path

import h5py
import numpy as np
import pytest

from dcaf_extract.cli import main as cli_main
from dcaf_extract.formats import torch
from dcaf_extract.snapshot import SnapshotError
from dcaf_extract.snapshot.series import SnapshotSeries

PC_CM, MSUN_G, MYR_S = 3.085677581491367e18, 1.988409870698051e33, 3.15576e13
L = 4 * PC_CM
NXB = 4
PARTICLE_NAMES = ("creation_time", "csgm", "mass", "posx", "posy", "posz", "tag")
PARTICLE_NAMES += ("velx", "vely", "velz")


def scalars(items, kind):
    dt = np.dtype([("name", "S80"), ("value", kind)])
    return np.array([(k.ljust(80).encode(), v) for k, v in items], dtype=dt)


def write_plot(path, t_myr, *, ndim=3):
    """One leaf block covering the domain, ``dens`` and ``gpot``."""
    nzb = NXB if ndim == 3 else 1
    with h5py.File(path, "w") as f:
        f["real scalars"] = scalars([("time", t_myr * MYR_S), ("dt", 1e10)], "f8")
        f["integer scalars"] = scalars(
            [("nxb", NXB), ("nyb", NXB), ("nzb", nzb), ("dimensionality", ndim)], "i4"
        )
        edges = [(a, lo) for a in "xyz" for lo in ("min", "max")]
        f["real runtime parameters"] = scalars(
            [(f"{a}{m}", 0.0 if m == "min" else L) for a, m in edges], "f8"
        )
        f["refine level"] = np.array([1], np.int32)
        f["node type"] = np.array([1], np.int32)
        f["gid"] = np.full((1, 15), -1, np.int32)
        f["bounding box"] = np.array([[[0.0, L]] * 3])
        f["block size"] = np.array([[L] * 3])
        f["coordinates"] = np.array([[L / 2] * 3])
        f["unknown names"] = np.array([[b"dens"], [b"gpot"]], dtype="S4")
        f["dens"] = np.full((1, nzb, NXB, NXB), 1e-21, np.float32)
        f["gpot"] = np.full((1, nzb, NXB, NXB), -1e10, np.float32)


def write_particles(path, t_myr, n, *, names=PARTICLE_NAMES):
    with h5py.File(path, "w") as f:
        f["real scalars"] = scalars([("time", t_myr * MYR_S)], "f8")
        f["localnp"] = np.array([n], np.int32)
        f["particle names"] = np.array([[x.ljust(24).encode()] for x in names], dtype="S24")
        table = np.zeros((n, len(names)))
        col = {x: i for i, x in enumerate(names)}
        rng = np.random.default_rng(n)
        for a in "xyz":
            table[:, col[f"pos{a}"]] = L / 2 + rng.normal(0, 0.2 * PC_CM, n)
            table[:, col[f"vel{a}"]] = rng.normal(0, 1e5, n)
        table[:, col["mass"]] = MSUN_G
        table[:, col["tag"]] = np.arange(1, n + 1)
        f["tracer particles"] = table


@pytest.fixture
def run_dir(tmp_path):
    d = tmp_path / "run"
    d.mkdir()
    for i in range(3):
        write_plot(d / f"torch_hdf5_plt_cnt_{i:04d}", float(i))
        write_particles(d / f"torch_hdf5_part_{i:04d}", float(i), 2 * i + 1)
    return d


def test_hand_written_flash_files_read(run_dir):
    s = SnapshotSeries.open(run_dir)
    assert len(s) == 3 and [s.n_stars(i) for i in range(3)] == [1, 3, 5]
    snap = s[1]
    assert snap.gas.n == NXB**3 and snap.stars.n == 3
    np.testing.assert_allclose(snap.gas.mass.sum(), 1e-21 * L**3 / MSUN_G, rtol=1e-6)


def test_particle_table_narrower_than_its_names(run_dir, capsys):
    """10 names, 9 columns: before, info passed and run ended in an IndexError traceback."""
    path = run_dir / "torch_hdf5_part_0001"
    with h5py.File(path, "r+") as f:
        table = f["tracer particles"][:, :-1]
        del f["tracer particles"]
        f["tracer particles"] = table
    with pytest.raises(SnapshotError, match=r"torch_hdf5_part_0001: tracer particles: shape"):
        torch.read_snapshot(run_dir / "torch_hdf5_plt_cnt_0001", particle_file=path)
    assert cli_main(["run", str(run_dir), "-o", str(run_dir.parent / "out")]) == 1
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith("dcaf-extract run: error: ") and "expected (n, 10)" in err
    assert not (run_dir.parent / "out" / "benchmark.ecsv").exists()


def test_a_two_dimensional_run_is_named(tmp_path, capsys):
    """Before: 'leaf cells cover 0 of the domain (a broken block tree)'."""
    d = tmp_path / "run2d"
    d.mkdir()
    write_plot(d / "torch_hdf5_plt_cnt_0000", 0.0, ndim=2)
    write_particles(d / "torch_hdf5_part_0000", 0.0, 1)
    assert cli_main(["info", str(d)]) == 1
    err = capsys.readouterr().err
    assert "torch_hdf5_plt_cnt_0000: a 2-D FLASH run ('integer scalars' dimensionality = 2)" in err


def test_particle_names_without_a_table_are_not_read_as_no_particles(run_dir):
    """Before: 'particle names' without 'tracer particles' (or localnp counting particles)
    was read as a snapshot without stars, in silence."""
    path = run_dir / "torch_hdf5_part_0002"
    with h5py.File(path, "r+") as f:
        del f["tracer particles"]
    with pytest.raises(
        SnapshotError,
        match=r"torch_hdf5_part_0002: 'particle names' but no 'tracer particles' table, "
        r"while localnp counts 5 particles",
    ):
        SnapshotSeries.open(run_dir).n_stars(2)
    assert cli_main(["info", str(run_dir)]) == 1


def test_one_dimensional_particle_names_read_the_same(run_dir):
    """(n,) names rather than FLASH's (n, 1): before, 'too many indices' without a file."""
    path = run_dir / "torch_hdf5_part_0002"
    plot = run_dir / "torch_hdf5_plt_cnt_0002"
    ref = torch.read_snapshot(plot, particle_file=path)
    with h5py.File(path, "r+") as f:
        names = f["particle names"][:, 0]
        del f["particle names"]
        f["particle names"] = names
    snap = torch.read_snapshot(plot, particle_file=path)
    np.testing.assert_array_equal(snap.stars.position, ref.stars.position)


def test_dangling_link_and_a_scalars_table_of_another_shape_are_named(run_dir):
    """Before: h5py's KeyError and numpy's IndexError tracebacks."""
    plot = run_dir / "torch_hdf5_plt_cnt_0001"
    with h5py.File(plot, "r+") as f:
        del f["dens"]
        f["dens"] = h5py.SoftLink("/nowhere")
    with pytest.raises(SnapshotError, match=r"plt_cnt_0001: 'dens' cannot be opened \(a dangling"):
        torch.read_snapshot(plot, particle_file=run_dir / "torch_hdf5_part_0001")
    with h5py.File(plot, "r+") as f:
        del f["real scalars"]
        f["real scalars"] = np.array([1.0, 2.0])
    with pytest.raises(SnapshotError, match=r"plt_cnt_0001: real scalars: float64 of shape"):
        torch.read_time_myr(plot)


def test_plot_files_of_two_base_names_are_noted(run_dir, tmp_path, capsys):
    write_plot(run_dir / "other_hdf5_plt_cnt_0000", 5.0)
    write_particles(run_dir / "other_hdf5_part_0000", 5.0, 2)
    s = SnapshotSeries.open(run_dir)
    assert len(s) == 4 and s.paths[-1].name == "other_hdf5_plt_cnt_0000"
    assert s.notes == [
        "plot files named in 2 ways (3 like torch_hdf5_plt_cnt_0000; 1 like "
        "other_hdf5_plt_cnt_0000) are read as one run, in time order; if they are two "
        "runs, give each a directory of its own"
    ]
    cli_main(["run", str(run_dir), "-o", str(tmp_path / "out"), "-q", "--bootstrap", "0"])
    assert f"dcaf-extract run: note: {s.notes[0]}" in capsys.readouterr().err


def _add_velocities(path, rng):
    """Add velx, vely, velz (cm/s, ~3 km/s) to a FLASH file; return them in km/s."""
    with h5py.File(path, "r+") as f:
        shape = f["dens"].shape
        want = rng.normal(0.0, 3.0, (*shape, 3))
        names = [n for n in f["unknown names"][:].ravel()]
        width = f["unknown names"].dtype.itemsize
        del f["unknown names"]
        rows = [n.ljust(width) for n in [*names, b"velx", b"vely", b"velz"]]
        f["unknown names"] = np.array([[n] for n in rows], dtype=f"S{width}")
        for k, v in enumerate(("velx", "vely", "velz")):
            f[v] = (want[..., k] * 1e5).astype(f["dens"].dtype)
    return want


def test_gas_velocities_are_read_where_the_file_holds_them(run_dir):
    """A plot file that lists velx, vely, velz (cm/s): the gas velocities in km/s;
    without them, none (and the gas flow of the budget is NaN)."""
    path = run_dir / "torch_hdf5_plt_cnt_0001"
    assert torch.read_snapshot(path).gas.velocity is None
    want = _add_velocities(path, np.random.default_rng(4))
    got = torch.read_snapshot(path)
    # one leaf block: its cells in FLASH's (z, y, x) order, as the positions are
    np.testing.assert_allclose(got.gas.velocity, want.reshape(-1, 3), rtol=1e-6)


def test_gas_velocities_through_yt_are_those_of_h5py(tmp_path):
    import shutil

    fixtures = Path(__file__).resolve().parents[2] / "fixtures" / "torch_plt"
    d = tmp_path / "plt"
    d.mkdir()
    for name in ("torch_hdf5_plt_cnt_0002", "torch_hdf5_part_0002", "stars0002.amuse"):
        shutil.copy(fixtures / name, d / name)
    _add_velocities(d / "torch_hdf5_plt_cnt_0002", np.random.default_rng(5))
    a = torch.read_snapshot(d / "torch_hdf5_plt_cnt_0002")
    b = torch.read_snapshot(d / "torch_hdf5_plt_cnt_0002", engine="yt")
    assert a.gas.velocity is not None and b.gas.velocity is not None
    ia, ib = (np.lexsort(s.gas.position.T[::-1]) for s in (a, b))
    np.testing.assert_allclose(b.gas.position[ib], a.gas.position[ia], rtol=1e-12)
    np.testing.assert_allclose(b.gas.velocity[ib], a.gas.velocity[ia], rtol=1e-6)
