"""TORCH / FLASH writer -> reader round trips on small PARAMESH hierarchies.

The right answers are known: the writer's inputs (stars, sinks, time), the leaf-cell sums
taken directly from the HDF5 file with h5py, and the analytic Plummer model.
"""

import h5py
import numpy as np
import pytest

from dcaf_extract.formats import torch as tf
from dcaf_extract.models import plummer
from dcaf_extract.snapshot import StarData
from dcaf_extract.synthetic.writers.torch import build_block_tree, write_torch_snapshot

GAS_MASS = 2.0e4  # Msun
SCALE = 1.0  # pc
BOX = 12.0  # pc
CENTER = np.array([1.0, -2.0, 0.5])  # pc
TIME = 1.75  # Myr
GRID = dict(max_level=3, base_blocks=2, nxb=8, cells_per_scale=4.0)


def _stars(rng, n, first_id, mass_range=(0.1, 5.0), spread=0.8):
    pos = CENTER + np.clip(rng.normal(0.0, spread, (n, 3)), -5.0, 5.0)
    return StarData(
        id=np.arange(first_id, first_id + n, dtype=np.int64),
        position=pos,
        velocity=rng.normal(0.0, 2.0, (n, 3)),
        mass=rng.uniform(*mass_range, n),
        formation_time=rng.uniform(0.0, TIME, n),
    )


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    rng = np.random.default_rng(7)
    stars = _stars(rng, 40, first_id=100)
    sinks = _stars(rng, 3, first_id=1, mass_range=(5.0, 30.0))
    directory = tmp_path_factory.mktemp("torch")
    paths = write_torch_snapshot(
        directory,
        12,
        time_myr=TIME,
        gas_mass=GAS_MASS,
        gas_scale_radius=SCALE,
        center_pc=CENTER,
        box_size_pc=BOX,
        stars=stars,
        sinks=sinks,
        **GRID,
    )
    snap = tf.read_snapshot(paths[0])
    return {"paths": paths, "stars": stars, "sinks": sinks, "snap": snap, "dir": directory}


def _leaf_and_all_sums(path):
    """Direct gas-mass sums (Msun) over leaf blocks and over all blocks, from h5py."""
    with h5py.File(path, "r") as f:
        node = f["node type"][:]
        dens = f["dens"][:].astype(np.float64)
        nxb = dens.shape[-1]
        vol = (f["block size"][:, 0] / nxb) ** 3
        per_block = dens.sum(axis=(1, 2, 3)) * vol
    return per_block[node == 1].sum() / tf.MSUN_G, per_block.sum() / tf.MSUN_G, node


def test_constants_are_astropys():
    import astropy.constants as const
    import astropy.units as u

    assert tf.MSUN_G == const.M_sun.cgs.value
    assert tf.PC_CM == u.pc.to(u.cm)
    assert tf.MYR_S == u.Myr.to(u.s)
    assert tf.DENS_CGS_PER_MSUN_PC3 == pytest.approx((u.Msun / u.pc**3).to(u.g / u.cm**3))


def test_files_written(written):
    names = [p.name for p in written["paths"]]
    assert names == ["torch_hdf5_plt_cnt_0012", "torch_hdf5_part_0012", "stars0012.amuse"]
    assert not [p for p in written["dir"].iterdir() if ".tmp" in p.name]


def test_gas_mass_is_the_leaf_sum_not_the_all_block_sum(written):
    snap = written["snap"]
    leaf, everything, node = _leaf_and_all_sums(written["paths"][0])
    assert np.any(node == 2) and np.any(node == 3)  # a real hierarchy with grandparents
    assert snap.gas.mass.sum() == pytest.approx(leaf, rel=1e-12)
    assert everything > 1.5 * leaf  # parents would double count
    assert snap.gas.n == np.count_nonzero(node == 1) * 8**3
    # the leaf cells tile the box exactly once
    assert (snap.gas.smoothing_length**3).sum() == pytest.approx(BOX**3, rel=1e-12)
    assert snap.gas.volume.sum() == pytest.approx(BOX**3, rel=1e-6)


@pytest.mark.parametrize("engine", ["h5py", "yt"])
def test_parent_values_are_ignored(written, tmp_path, engine):
    """Corrupt every parent block: the leaf-cell answer must not move (either engine)."""
    src = written["paths"][0]
    for p in written["paths"][:2]:
        (tmp_path / p.name).write_bytes(p.read_bytes())
    path = tmp_path / src.name
    with h5py.File(path, "r+") as f:
        parents = np.flatnonzero(f["node type"][:] != 1)
        for n in parents:
            f["dens"][n] = 1.0e10 * f["dens"][n]
    snap = tf.read_snapshot(path, engine=engine)
    assert snap.meta["engine"] == engine
    assert snap.gas.mass.sum() == pytest.approx(written["snap"].gas.mass.sum(), rel=1e-12)


def test_parents_hold_restricted_children(written):
    with h5py.File(written["paths"][0], "r") as f:
        gid = f["gid"][:]
        node = f["node type"][:]
        dens = f["dens"][:].astype(np.float64)
        level = f["refine level"][:]
    n = np.flatnonzero(node == 2)[0]
    children = gid[n, 7:] - 1
    assert np.all(level[children] == level[n] + 1)
    assert np.all(gid[children, 6] - 1 == n)
    # child c = cx + 2 cy + 4 cz covers the parent's octant (cz, cy, cx) in (z, y, x) order
    c = children[5]  # cx = 1, cy = 0, cz = 1
    coarse = dens[c].reshape(4, 2, 4, 2, 4, 2).mean(axis=(1, 3, 5))
    np.testing.assert_allclose(dens[n][4:, :4, 4:], coarse, rtol=2e-7)


def test_gas_fields_match_plummer(written):
    snap = written["snap"]
    r = np.linalg.norm(snap.gas.position - CENTER, axis=1)
    # potential: point values at cell centres, single precision
    np.testing.assert_allclose(
        snap.gas.potential, plummer.potential(r, GAS_MASS, SCALE), rtol=1e-6
    )
    # density: 2^3-point cell averages of a smooth profile
    rho = plummer.density(r, GAS_MASS, SCALE)
    np.testing.assert_allclose(snap.gas.density, rho, rtol=0.05)
    # enclosed mass to discretisation accuracy (cells cut by the sphere)
    for radius in (1.0, 2.0, 4.0):
        m_in = snap.gas.mass[r < radius].sum()
        assert m_in == pytest.approx(plummer.enclosed_mass(radius, GAS_MASS, SCALE), rel=0.05)
    # mass in the box: the Plummer mass inside the cube, below the total
    assert 0.9 * GAS_MASS < snap.gas.mass.sum() < GAS_MASS
    np.testing.assert_allclose(snap.center, CENTER, rtol=0, atol=1e-12)


def test_stars_and_sinks_round_trip(written):
    snap, stars, sinks = written["snap"], written["stars"], written["sinks"]
    assert snap.code == "torch"
    assert snap.time == pytest.approx(TIME, rel=1e-15)
    assert tf.read_time_myr(written["paths"][0]) == pytest.approx(TIME, rel=1e-15)
    for got, want in ((snap.stars, stars), (snap.sinks, sinks)):
        order = np.argsort(want.id)
        np.testing.assert_array_equal(got.id, want.id[order])
        np.testing.assert_allclose(got.position, want.position[order], rtol=1e-14, atol=0)
        np.testing.assert_allclose(got.velocity, want.velocity[order], rtol=1e-14, atol=0)
        np.testing.assert_allclose(got.mass, want.mass[order], rtol=1e-14, atol=0)
        np.testing.assert_allclose(
            got.formation_time, want.formation_time[order], rtol=1e-14, atol=0
        )
    assert not set(snap.stars.id) & set(snap.sinks.id)


def test_file_units_are_cgs(written):
    stars = written["stars"]
    with h5py.File(written["paths"][1], "r") as f:
        names = [n[0].decode().strip() for n in f["particle names"][:]]
        table = f["tracer particles"][:]
        localnp = f["localnp"][:]
    assert table.dtype == np.float64
    col = {n: table[:, i] for i, n in enumerate(names)}
    k = np.flatnonzero(col["tag"] == stars.id[0])[0]
    assert col["posx"][k] == pytest.approx(stars.position[0, 0] * 3.085677581491367e18, rel=1e-15)
    assert col["velz"][k] == pytest.approx(stars.velocity[0, 2] * 1e5, rel=1e-15)
    assert col["mass"][k] == pytest.approx(stars.mass[0] * 1.988409870698051e33, rel=1e-15)
    assert col["csgm"][k] == 0.0
    assert np.count_nonzero(col["csgm"] != 0) == written["sinks"].n
    assert localnp.sum() == len(table)
    # particles are stored block by block, in their leaf block
    blk = col["blk"].astype(int) - 1
    assert np.all(np.diff(blk) >= 0)
    with h5py.File(written["paths"][0], "r") as f:
        bbox = f["bounding box"][:]
        node = f["node type"][:]
        assert f["dens"].dtype == np.float32
        for var in ("dens", "gpot"):
            assert f[var].attrs["minimum"] == f[var][:].min()
            assert f[var].attrs["maximum"] == f[var][:].max()
    assert np.all(node[blk] == 1)
    pos = np.column_stack([col["posx"], col["posy"], col["posz"]])
    assert np.all((pos >= bbox[blk, :, 0]) & (pos < bbox[blk, :, 1]))


def test_yt_loads_it_as_flash(written):
    import yt
    from yt.frontends.flash.data_structures import FLASHDataset, FLASHParticleDataset

    ds = yt.load(str(written["paths"][0]))
    assert isinstance(ds, FLASHDataset)
    assert ds.index.max_level == GRID["max_level"] - 1
    ad = ds.all_data()
    assert ad["flash", "dens"].size == written["snap"].gas.n
    assert ad["io", "particle_mass"].size == written["stars"].n + written["sinks"].n
    np.testing.assert_allclose(float(ds.current_time.to("s")), TIME * tf.MYR_S, rtol=1e-15)
    pds = yt.load(str(written["paths"][1]))
    assert isinstance(pds, FLASHParticleDataset)


def test_checkpoint_variant(tmp_path, written):
    paths = write_torch_snapshot(
        tmp_path,
        12,
        time_myr=TIME,
        gas_mass=GAS_MASS,
        gas_scale_radius=SCALE,
        center_pc=CENTER,
        box_size_pc=BOX,
        stars=written["stars"],
        sinks=written["sinks"],
        kind="chk",
        **GRID,
    )
    assert [p.name for p in paths] == ["torch_hdf5_chk_0012", "stars0012.amuse"]
    with h5py.File(paths[0], "r") as f:
        assert f["dens"].dtype == np.float64 and "tracer particles" in f
    assert tf.find_snapshots(tmp_path) == [paths[0]]
    snap = tf.read_snapshot(paths[0])
    leaf, _, _ = _leaf_and_all_sums(paths[0])
    assert snap.gas.mass.sum() == pytest.approx(leaf, rel=1e-12)
    assert snap.gas.mass.sum() == pytest.approx(written["snap"].gas.mass.sum(), rel=1e-6)
    np.testing.assert_array_equal(snap.stars.id, written["snap"].stars.id)
    np.testing.assert_array_equal(snap.sinks.id, written["snap"].sinks.id)
    np.testing.assert_allclose(snap.stars.position, written["snap"].stars.position, rtol=1e-15)
    assert snap.meta["kind"] == "chk" and snap.meta["precision"] == "float64"


def test_amuse_star_source(written):
    snap = tf.read_snapshot(written["paths"][0], star_source="amuse")
    ref = written["snap"].stars
    np.testing.assert_array_equal(snap.stars.id, ref.id)
    np.testing.assert_allclose(snap.stars.position, ref.position, rtol=1e-15)
    np.testing.assert_allclose(snap.stars.velocity, ref.velocity, rtol=1e-15)
    np.testing.assert_allclose(snap.stars.mass, ref.mass, rtol=1e-15)
    np.testing.assert_allclose(snap.stars.formation_time, ref.formation_time, rtol=1e-15)
    assert snap.meta["star_source"] == "amuse"


def test_no_stars_yet(tmp_path):
    paths = write_torch_snapshot(
        tmp_path,
        0,
        time_myr=0.0,
        gas_mass=GAS_MASS,
        gas_scale_radius=SCALE,
        center_pc=CENTER,
        box_size_pc=BOX,
        stars=StarData.empty(),
        max_level=2,
    )
    snap = tf.read_snapshot(paths[0])
    assert snap.stars.n == 0 and snap.sinks.n == 0 and snap.time == 0.0
    assert snap.gas.n == 8 * 8 * 512  # 8 roots refined once everywhere (2 blocks per axis)


def test_stellar_potential_on_the_grid(tmp_path, rng):
    stars = _stars(rng, 5, first_id=1)
    paths = write_torch_snapshot(
        tmp_path,
        1,
        time_myr=TIME,
        gas_mass=GAS_MASS,
        gas_scale_radius=SCALE,
        center_pc=CENTER,
        box_size_pc=BOX,
        stars=stars,
        max_level=2,
        stellar_potential=True,
        softening_pc=0.05,
        double=True,
    )
    snap = tf.read_snapshot(paths[0], with_bgpt=True)
    pick = rng.choice(snap.gas.n, 50, replace=False)
    d = np.linalg.norm(snap.gas.position[pick, None, :] - stars.position[None], axis=-1)
    want = -4.30091e-3 * (stars.mass / np.sqrt(d**2 + 0.05**2)).sum(axis=1)
    np.testing.assert_allclose(snap.meta["bgpt"][pick], want, rtol=1e-9)


def test_tree_is_balanced_and_tiles_the_box():
    tree = build_block_tree(
        domain_lo=np.zeros(3),
        box_size=8.0,
        base_blocks=1,
        max_level=6,
        gas_center=np.array([1.0, 1.0, 1.0]),
        scale_radius=0.2,
        cells_per_scale=4.0,
        nxb=8,
    )
    leaves = tree.leaves
    assert (tree.size[leaves] ** 3).sum() == pytest.approx(512.0, rel=1e-12)
    assert tree.level.max() == 6
    # 2:1 balance: leaves that touch (faces, edges, corners) differ by at most one level
    lo, hi, lev = tree.lo[leaves], tree.lo[leaves] + tree.size[leaves, None], tree.level[leaves]
    touch = np.all(
        (lo[:, None, :] <= hi[None, :, :] + 1e-12) & (lo[None, :, :] <= hi[:, None, :] + 1e-12),
        axis=-1,
    )
    assert np.abs(lev[:, None] - lev[None, :])[touch].max() == 1
    # parents come before their children in file order
    has_parent = tree.parent >= 0
    assert np.all(tree.parent[has_parent] < np.flatnonzero(has_parent))


def test_larger_grid(tmp_path):
    """A 10^5-cell, 5-level grid: the mass in the box lies between the sphere and M."""
    paths = write_torch_snapshot(
        tmp_path,
        2,
        time_myr=1.0,
        gas_mass=GAS_MASS,
        gas_scale_radius=SCALE,
        center_pc=np.zeros(3),
        box_size_pc=16.0,
        stars=StarData.empty(),
        with_amuse_file=False,
        max_level=5,
        base_blocks=2,
        cells_per_scale=8.0,
    )
    leaf, _, node = _leaf_and_all_sums(paths[0])
    assert np.count_nonzero(node == 1) * 512 > 1e5
    inscribed = plummer.enclosed_mass(8.0, GAS_MASS, SCALE)  # sphere inside the cube
    circumscribed = plummer.enclosed_mass(8.0 * np.sqrt(3.0), GAS_MASS, SCALE)
    assert inscribed < leaf < circumscribed


def test_gas_off_the_domain_centre(tmp_path):
    gas_center = np.array([3.0, 4.0, 5.0])
    paths = write_torch_snapshot(
        tmp_path,
        3,
        time_myr=0.5,
        gas_mass=GAS_MASS,
        gas_scale_radius=SCALE,
        center_pc=gas_center,
        box_size_pc=BOX,
        domain_lo_pc=np.zeros(3),
        stars=StarData.empty(),
        max_level=3,
        base_blocks=1,
        cells_per_scale=4.0,
    )
    snap = tf.read_snapshot(paths[0])
    np.testing.assert_allclose(snap.center, np.full(3, BOX / 2), rtol=1e-15)
    assert snap.gas.position.min() > 0 and snap.gas.position.max() < BOX
    r = np.linalg.norm(snap.gas.position - gas_center, axis=1)
    np.testing.assert_allclose(
        snap.gas.potential, plummer.potential(r, GAS_MASS, SCALE), rtol=1e-6
    )
    # the densest cells sit at the gas centre, at the finest level
    k = np.argmax(snap.gas.density)
    assert np.all(np.abs(snap.gas.position[k] - gas_center) <= snap.gas.smoothing_length[k])
    assert snap.gas.smoothing_length[k] == snap.gas.smoothing_length.min()
    snap2 = tf.read_snapshot(paths[0], center=gas_center)
    np.testing.assert_array_equal(snap2.center, gas_center)


@pytest.mark.parametrize("kind", ["plt", "chk"])
def test_h5py_engine_gives_the_same_cells_as_yt(written, tmp_path, kind):
    path = written["paths"][0]
    if kind == "chk":
        path = write_torch_snapshot(
            tmp_path,
            12,
            time_myr=TIME,
            gas_mass=GAS_MASS,
            gas_scale_radius=SCALE,
            center_pc=CENTER,
            box_size_pc=BOX,
            stars=written["stars"],
            sinks=written["sinks"],
            kind="chk",
            stellar_potential=True,
            **GRID,
        )[0]
    a = tf.read_snapshot(path, engine="yt", with_bgpt=True)
    b = tf.read_snapshot(path, engine="h5py", with_bgpt=True)
    assert b.meta["engine"] == "h5py" and a.meta["engine"] == "yt"
    ia = np.lexsort(a.gas.position.T)
    ib = np.lexsort(b.gas.position.T)
    np.testing.assert_allclose(a.gas.position[ia], b.gas.position[ib], rtol=1e-13, atol=0)
    for name in ("mass", "density", "potential", "smoothing_length"):
        np.testing.assert_allclose(
            getattr(a.gas, name)[ia], getattr(b.gas, name)[ib], rtol=1e-13, atol=0
        )
    np.testing.assert_allclose(a.meta["bgpt"][ia], b.meta["bgpt"][ib], rtol=1e-13, atol=0)
    if kind == "chk":
        assert np.any(b.meta["bgpt"] != 0)
    for which in ("stars", "sinks"):
        sa, sb = getattr(a, which), getattr(b, which)
        np.testing.assert_array_equal(sa.id, sb.id)
        np.testing.assert_array_equal(sa.position, sb.position)
        np.testing.assert_array_equal(sa.formation_time, sb.formation_time)
    np.testing.assert_array_equal(a.center, b.center)
    assert a.meta["n_blocks"] == b.meta["n_blocks"] and a.meta["max_level"] == b.meta["max_level"]
