"""Writer -> reader round trips: masses, counts, IDs, times, units (single and multi-file)."""

import h5py
import numpy as np
import pytest

from dcaf_extract import synthetic
from dcaf_extract.constants import KMS_PER_PC_PER_MYR
from dcaf_extract.formats import starforge, yt_support
from dcaf_extract.models import plummer
from dcaf_extract.snapshot import GasData, StarData
from dcaf_extract.synthetic.writers.starforge import write_starforge_snapshot

from .conftest import N_GAS, read_cached

F32 = 2e-7  # float32 fields: relative rounding


def _expected_gas(series, gas_model, t):
    src = synthetic.PlummerGasSource(
        gas_model, N_GAS, np.random.SeedSequence(7).spawn(3)[1], center=series.center
    )
    return src.at(t)(0, N_GAS)


@pytest.mark.parametrize("layout", ["single", "multi"])
def test_gas_round_trip(layout, request, gas_model, times):
    series = request.getfixturevalue(layout)
    for i in (0, 2, 5):
        snap = read_cached(series.paths[i])
        t = times[i]
        assert snap.code == "starforge"
        assert snap.time == pytest.approx(t, abs=1e-12)
        assert snap.gas.n == N_GAS
        m_pl, r_pl = float(gas_model.mass(t)), float(gas_model.scale_radius(t))
        np.testing.assert_allclose(snap.gas.mass, m_pl / N_GAS, rtol=F32)
        assert snap.gas.mass.sum() == pytest.approx(m_pl, rel=F32)
        exp = _expected_gas(series, gas_model, t)
        np.testing.assert_allclose(snap.gas.position, exp.position, rtol=1e-14)
        r = np.linalg.norm(snap.gas.position - series.center, axis=1)
        np.testing.assert_allclose(snap.gas.density, plummer.density(r, m_pl, r_pl), rtol=F32)
        np.testing.assert_allclose(snap.gas.potential, plummer.potential(r, m_pl, r_pl), rtol=F32)
        np.testing.assert_allclose(snap.gas.velocity, exp.velocity, rtol=F32, atol=1e-12)
        assert snap.gas.smoothing_length is not None and np.all(snap.gas.smoothing_length > 0)
        np.testing.assert_allclose(snap.center, series.center, rtol=1e-14)


@pytest.mark.parametrize("layout", ["single", "multi"])
def test_stars_round_trip(layout, request, times):
    series = request.getfixturevalue(layout)
    births = series.births
    for i in range(len(times)):
        snap = read_cached(series.paths[i])
        exp = synthetic.stars_at(births, times, i, center=series.center)
        order = np.argsort(snap.stars.id)
        assert snap.stars.n == exp.n == np.sum(births.t_birth <= times[i] + 1e-9)
        np.testing.assert_array_equal(snap.stars.id[order], exp.id)
        np.testing.assert_allclose(snap.stars.position[order], exp.position, rtol=1e-14)
        np.testing.assert_allclose(snap.stars.velocity[order], exp.velocity, rtol=F32)
        np.testing.assert_allclose(snap.stars.mass[order], exp.mass, rtol=F32)
        np.testing.assert_allclose(
            snap.stars.formation_time[order], exp.formation_time, rtol=1e-14, atol=1e-14
        )
    assert read_cached(series.paths[0]).stars.n == 0
    with h5py.File(starforge.snapshot_files(series.paths[0])[0]) as f:
        assert "PartType5" not in f  # before the first star, as GIZMO writes it


def test_first_appearance_is_birth_phase_space(single, times):
    """A star's first snapshot carries its birth position and velocity; then it drifts."""
    b = single.births
    snaps = [read_cached(p) for p in single.paths]
    first_seen = {}
    for s in snaps:
        for k, sid in enumerate(s.stars.id):
            first_seen.setdefault(int(sid), (s, k))
    assert len(first_seen) == b.n
    idx = {int(s): j for j, s in enumerate(b.id)}
    for sid, (s, k) in first_seen.items():
        j = idx[sid]
        np.testing.assert_allclose(s.stars.position[k] - single.center, b.position[j], atol=1e-10)
        np.testing.assert_allclose(s.stars.velocity[k], b.velocity[j], rtol=F32)
    # drift between the last two snapshots: x(t2) - x(t1) = v (t2 - t1)
    s1, s2 = snaps[-2], snaps[-1]
    dx = s2.stars.position - s1.stars.position
    np.testing.assert_array_equal(s1.stars.id, s2.stars.id)
    np.testing.assert_allclose(
        dx,
        s1.stars.velocity * (times[-1] - times[-2]) / KMS_PER_PC_PER_MYR,
        rtol=1e-6,
        atol=1e-9,
    )


def test_multi_file_equals_single(single, multi):
    files = starforge.snapshot_files(multi.paths[3])
    assert [f.name for f in files] == [f"snapshot_003.{k}.hdf5" for k in range(3)]
    counts = []
    for f in files:
        with h5py.File(f) as h:
            counts.append(h["Header"].attrs["NumPart_ThisFile"][[0, 5]])
            np.testing.assert_array_equal(
                h["Header"].attrs["NumPart_Total"][[0, 5]], [N_GAS, multi.births.n]
            )
    assert np.sum(counts, axis=0).tolist() == [N_GAS, multi.births.n]
    a = read_cached(single.paths[3])
    b = read_cached(multi.paths[3])
    ia, ib = np.argsort(a.stars.id), np.argsort(b.stars.id)
    np.testing.assert_array_equal(a.stars.id[ia], b.stars.id[ib])
    np.testing.assert_array_equal(a.stars.mass[ia], b.stars.mass[ib])
    np.testing.assert_array_equal(np.sort(a.gas.position[:, 0]), np.sort(b.gas.position[:, 0]))


def test_header_has_starforge_fields(single):
    h = starforge.read_header(single.paths[2])
    for key in (
        "Time",
        "NumPart_ThisFile",
        "NumPart_Total",
        "NumPart_Total_HighWord",
        "MassTable",
        "Redshift",
        "BoxSize",
        "NumFilesPerSnapshot",
        "Omega0",
        "OmegaLambda",
        "HubbleParam",
        "Flag_Sfr",
        "Flag_Cooling",
        "Flag_StellarAge",
        "Flag_Metals",
        "Flag_Feedback",
        "Flag_DoublePrecision",
        "GIZMO_version",
        "ComovingIntegrationOn",
        "UnitLength_In_CGS",
        "UnitMass_In_CGS",
        "UnitVelocity_In_CGS",
    ):
        assert key in h, key
    assert h["UnitVelocity_In_CGS"] == 100.0  # m/s code velocity
    # time in code units pc / (m/s) = 977.79 Myr
    assert h["Time"] * 977.7923542981722 == pytest.approx(3.0, rel=1e-12)
    assert h["BoxSize"] * starforge.GizmoUnits.from_header(h).length_pc == pytest.approx(
        single.box_size_pc, rel=1e-14
    )


def test_yt_loads_with_gizmo_frontend(single, multi):
    import yt

    for path in (single.paths[3], multi.paths[3]):
        target = starforge.snapshot_files(path)[0] if path.is_file() else path
        units = starforge.GizmoUnits.from_header(
            starforge.read_header(
                target if target.is_file() else starforge.snapshot_files(path)[0]
            )
        )
        ds = yt.load(str(target), unit_base=units.unit_base)
        assert type(ds).__name__ == "GizmoDataset"
        assert float(ds.current_time.to("Myr")) == pytest.approx(5.0, rel=1e-12)
        ad = ds.all_data()
        assert float(ad["PartType0", "Masses"].sum().to("Msun")) == pytest.approx(1.4e4, rel=1e-6)
        assert len(ad["PartType5", "ParticleIDs"]) == single.births.n
        # yt's trap: without unit_base the same file reads in kpc
        ds_raw = yt.load(str(target))
        assert float(ds_raw.length_unit.to("kpc")) == pytest.approx(1.0)


def _one(tmp_path, *, units=None, double=False, n=50):
    rng = np.random.default_rng(3)
    gas = GasData(
        position=50.0 + rng.normal(size=(n, 3)),
        mass=rng.uniform(0.1, 1.0, n),
        density=rng.uniform(1.0, 100.0, n),
        potential=-rng.uniform(1.0, 10.0, n),
        velocity=rng.normal(size=(n, 3)),
    )
    stars = StarData(
        id=np.array([11, 5, 900], dtype=np.int64),
        position=50.0 + rng.normal(size=(3, 3)),
        velocity=rng.normal(size=(3, 3)),
        mass=np.array([0.3, 12.0, 1.5]),
        formation_time=np.array([0.5, 1.25, 2.0]),
    )
    files = write_starforge_snapshot(
        tmp_path,
        7,
        time_myr=2.5,
        gas=gas,
        stars=stars,
        box_size_pc=100.0,
        units=units,
        double=double,
    )
    return files, gas, stars


@pytest.mark.parametrize(
    "units",
    [
        None,
        {
            "UnitLength_In_CGS": 3.085678e21,
            "UnitMass_In_CGS": 1.989e43,
            "UnitVelocity_In_CGS": 1e5,
        },
    ],
    ids=["starforge", "gadget-kpc"],
)
def test_units_from_header(tmp_path, units):
    files, gas, stars = _one(tmp_path, units=units, double=True)
    assert files[0].name == "snapshot_007.hdf5"
    snap = starforge.read_snapshot(files[0])
    assert snap.time == pytest.approx(2.5, rel=1e-13)
    np.testing.assert_allclose(snap.gas.position, gas.position, rtol=1e-13)
    np.testing.assert_allclose(snap.gas.mass, gas.mass, rtol=1e-13)
    np.testing.assert_allclose(snap.gas.density, gas.density, rtol=1e-13)
    np.testing.assert_allclose(snap.gas.potential, gas.potential, rtol=1e-13)
    np.testing.assert_allclose(snap.gas.velocity, gas.velocity, rtol=1e-13)
    np.testing.assert_array_equal(snap.stars.id, stars.id)
    np.testing.assert_allclose(snap.stars.mass, stars.mass, rtol=1e-13)
    np.testing.assert_allclose(snap.stars.formation_time, stars.formation_time, rtol=1e-13)
    np.testing.assert_allclose(snap.center, [50.0, 50.0, 50.0], rtol=1e-13)


def test_missing_units_fall_back_with_warning(tmp_path):
    files, gas, _ = _one(tmp_path, double=True)
    with h5py.File(files[0], "r+") as f:
        for k in ("UnitLength_In_CGS", "UnitMass_In_CGS", "UnitVelocity_In_CGS"):
            del f["Header"].attrs[k]
    with pytest.warns(starforge.UnitsFallbackWarning, match="snapshot_007.hdf5"):
        snap = starforge.read_snapshot(files[0])
    np.testing.assert_allclose(snap.gas.position, gas.position, rtol=1e-13)
    np.testing.assert_allclose(snap.gas.velocity, gas.velocity, rtol=1e-13)


def test_stellar_formation_time_and_masses_fallbacks(tmp_path):
    """Without BH_Mass and ProtoStellarAge: Masses and StellarFormationTime are used."""
    files, _, stars = _one(tmp_path, double=True)
    with h5py.File(files[0], "r+") as f:
        g = f["PartType5"]
        g["Masses"][...] = 2 * g["BH_Mass"][...]
        del g["BH_Mass"]
        g.move("ProtoStellarAge", "StellarFormationTime")
    snap = starforge.read_snapshot(files[0])
    np.testing.assert_allclose(snap.stars.mass, 2 * stars.mass, rtol=1e-13)
    np.testing.assert_allclose(snap.stars.formation_time, stars.formation_time, rtol=1e-13)


def test_index_file_placement(tmp_path, multi, monkeypatch):
    path = multi.paths[1]
    beside = starforge.index_filename(path)
    assert beside.parent == starforge.snapshot_files(path)[0].parent
    idx = tmp_path / "idx"
    snap = starforge.read_snapshot(path, index_dir=idx, engine="yt")
    assert snap.gas.n == N_GAS
    written = list(idx.glob("*.ewah"))
    assert len(written) == 1 and written[0].name.startswith("snapshot_001.0.hdf5.")
    # a read-only snapshot directory: the cache ($DCAF_CACHE) is used instead
    monkeypatch.setenv("DCAF_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(yt_support.os, "access", lambda p, mode: False)
    cached = starforge.index_filename(path)
    assert cached.parent == tmp_path / "cache" / "yt-index"


def test_large_ids_and_block_writing(tmp_path, gas_model):
    """Block source with blocks smaller than a file; all particles written exactly once."""
    src = synthetic.PlummerGasSource(gas_model, 2500, 1, center=(100.0, 100.0, 100.0))
    src.SAMPLE_BLOCK = 1000  # sampling blocks, write blocks and files all misaligned
    files = write_starforge_snapshot(
        tmp_path,
        0,
        time_myr=1.0,
        gas=src.at(1.0),
        n_gas=2500,
        stars=StarData.empty(),
        box_size_pc=200.0,
        n_files=2,
        block_size=700,
    )
    ids = []
    for f in files:
        with h5py.File(f) as h:
            ids.append(h["PartType0/ParticleIDs"][...])
            assert "PartType5" not in h
    np.testing.assert_array_equal(np.concatenate(ids), np.arange(1, 2501))
    snap = starforge.read_snapshot(files[0].parent)
    np.testing.assert_allclose(
        np.sort(snap.gas.position[:, 2]), np.sort(src.at(1.0)(0, 2500).position[:, 2]), rtol=1e-14
    )


@pytest.mark.parametrize("layout", ["single", "multi"])
def test_h5py_engine_equals_yt(layout, request):
    series = request.getfixturevalue(layout)
    path = series.paths[4]
    a = read_cached(path, engine="yt")
    b = starforge.read_snapshot(path, engine="h5py")
    assert b.meta["engine"] == "h5py" and a.meta["engine"] == "yt"
    assert b.time == a.time
    for name in ("position", "mass", "density", "potential", "velocity", "smoothing_length"):
        # same arrays, same order; unit conversions differ in the last bit
        np.testing.assert_allclose(getattr(b.gas, name), getattr(a.gas, name), rtol=1e-14)
    np.testing.assert_array_equal(b.stars.id, a.stars.id)
    for name in ("position", "velocity", "mass", "formation_time"):
        np.testing.assert_allclose(getattr(b.stars, name), getattr(a.stars, name), rtol=1e-14)
    np.testing.assert_allclose(b.center, a.center, rtol=1e-14)
    with pytest.raises(ValueError, match="engine must be one of"):
        starforge.read_snapshot(path, engine="pandas")


def test_default_engine_is_h5py_and_writes_no_index(multi):
    """The default reader leaves the user's directory alone (no yt .ewah files)."""
    path = multi.paths[2]
    before = set(starforge.snapshot_files(path)[0].parent.iterdir())
    snap = starforge.read_snapshot(path)
    assert snap.meta["engine"] == "h5py" == starforge.DEFAULT_ENGINE
    assert set(starforge.snapshot_files(path)[0].parent.iterdir()) == before


@pytest.mark.parametrize("engine", ["h5py", "yt"])
def test_gas_fields_reads_only_what_is_asked(single, engine):
    path = single.paths[3]
    full = read_cached(path, engine=engine)
    lean = starforge.read_snapshot(path, engine=engine, gas_fields=("potential",))
    assert lean.gas.velocity is None and lean.gas.smoothing_length is None
    assert lean.meta["gas_fields"] == ["position", "mass", "density", "potential"]
    assert full.meta["gas_fields"] == [
        "position",
        "mass",
        "density",
        "velocity",
        "smoothing_length",
        "potential",
    ]
    for name in ("position", "mass", "density", "potential"):
        np.testing.assert_array_equal(getattr(lean.gas, name), getattr(full.gas, name))
    np.testing.assert_array_equal(lean.stars.position, full.stars.position)
    with pytest.raises(ValueError, match=r"gas_fields: unknown field.*temperature"):
        starforge.read_snapshot(path, gas_fields=("temperature",))


@pytest.mark.parametrize("engine", ["h5py", "yt"])
def test_gas_mass_from_the_header_mass_table(tmp_path, engine):
    """GADGET convention: equal-mass gas may have no Masses block, only MassTable[0]."""
    units = {"UnitLength_In_CGS": 3.085678e18, "UnitMass_In_CGS": 2 * 1.989e33}
    files, gas, _ = _one(tmp_path, units={**starforge.STARFORGE_UNITS, **units})
    with h5py.File(files[0], "r+") as f:
        del f["PartType0/Masses"]
        table = f["Header"].attrs["MassTable"].copy()
        table[0] = 0.25  # code units: 0.5 Msun here
        f["Header"].attrs["MassTable"] = table
    snap = starforge.read_snapshot(files[0], engine=engine)
    mass_msun = 0.25 * starforge.GizmoUnits.from_header(starforge.read_header(files[0])).mass_msun
    assert mass_msun == pytest.approx(0.5, rel=1e-3)
    np.testing.assert_array_equal(snap.gas.mass, np.full(len(gas.mass), mass_msun))
    np.testing.assert_allclose(snap.gas.density, gas.density, rtol=F32)
    summary = starforge.read_summary(files[0])
    assert summary["gas_mass_msun"] == pytest.approx(len(gas.mass) * mass_msun, rel=1e-12)


def test_header_cache_sees_a_rewritten_file(tmp_path):
    """Headers are cached per (path, size, mtime): a file changed in place is re-read."""
    import os

    files, _, _ = _one(tmp_path)
    assert starforge.read_header(files[0])["Time"] == pytest.approx(2.5 / 977.7923542981722)
    st = files[0].stat()
    with h5py.File(files[0], "r+") as f:
        f["Header"].attrs["Time"] = 2.0 * f["Header"].attrs["Time"]
    os.utime(files[0], ns=(st.st_atime_ns, st.st_mtime_ns + 1))  # even within one tick
    assert starforge.read_time_myr(files[0]) == pytest.approx(5.0, rel=1e-12)
    header = starforge.read_header(files[0])
    header["Time"] = -1.0  # callers get a copy: the cache is not theirs to change
    assert starforge.read_time_myr(files[0]) == pytest.approx(5.0, rel=1e-12)


def test_no_masses_and_no_mass_table_is_named(tmp_path):
    files, _, _ = _one(tmp_path)
    with h5py.File(files[0], "r+") as f:
        del f["PartType0/Masses"]
        f["Header"].attrs["MassTable"] = np.zeros(6)
    with pytest.raises(starforge.SnapshotError, match=r"snapshot_007.*Masses missing.*MassTable"):
        starforge.read_snapshot(files[0])


@pytest.mark.parametrize("engine", ["h5py", "yt"])
def test_old_gizmo_without_version_reads_the_same(tmp_path, engine):
    """Pre-2021 GIZMO files lack GIZMO_version (yt takes them for Gadget): same result."""
    files, gas, stars = _one(tmp_path, double=True)
    with h5py.File(files[0], "r+") as f:
        del f["Header"].attrs["GIZMO_version"]
    snap = starforge.read_snapshot(files[0], engine=engine)
    np.testing.assert_allclose(snap.gas.position, gas.position, rtol=1e-13)
    np.testing.assert_allclose(snap.gas.potential, gas.potential, rtol=1e-13)
    np.testing.assert_allclose(snap.stars.mass, stars.mass, rtol=1e-13)
    assert snap.time == pytest.approx(2.5, rel=1e-13)


def test_writer_memory_is_bounded_by_blocks(tmp_path, gas_model):
    """The writer asks the gas source for at most block_size particles at a time."""
    src = synthetic.PlummerGasSource(gas_model, 5000, 2, center=(100.0, 100.0, 100.0))
    block = src.at(2.0)
    asked = []

    def spy(start, stop):
        asked.append(stop - start)
        return block(start, stop)

    write_starforge_snapshot(
        tmp_path,
        1,
        time_myr=2.0,
        gas=spy,
        n_gas=5000,
        stars=StarData.empty(),
        box_size_pc=200.0,
        n_files=3,
        block_size=1024,
    )
    assert max(asked) <= 1024 and sum(asked) == 5000
