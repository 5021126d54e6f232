"""The synthetic writer: birth sampling, the TORCH layout through write_series, options."""

import shutil

import numpy as np
import pytest

from dcaf_extract import synthetic
from dcaf_extract.constants import G_PC_KMS2_PER_MSUN
from dcaf_extract.formats import starforge
from dcaf_extract.models import plummer
from dcaf_extract.snapshot import SnapshotError
from dcaf_extract.snapshot.series import SnapshotSeries


def test_sample_births(gas_model, rng):
    f = synthetic.StarFormation(M_star=500.0, eta_r=0.5, eta_sigma=0.3, kappa_sigma=1.8)
    b = synthetic.sample_births(gas_model, f, rng)
    assert b.t_birth[0] == gas_model.t0  # the first star defines t0
    assert np.all(np.diff(b.t_birth) >= 0) and b.t_birth[-1] <= gas_model.t_ge
    assert 500.0 <= b.mass.sum() < 500.0 + b.mass.max()
    assert len(np.unique(b.id)) == b.n
    assert b.R_pl_star == pytest.approx(0.5 * 5.0)
    assert b.sigma0 == pytest.approx(0.3 * np.sqrt(G_PC_KMS2_PER_MSUN * 1.4e4 / 5.0))
    eq = synthetic.sample_births(gas_model, synthetic.StarFormation(M_star=100.0, n_stars=50), rng)
    np.testing.assert_allclose(eq.mass, 2.0)


def test_static_gas_series_keeps_particles(tmp_path):
    gas = synthetic.StaticPlummerGas(M0=2000.0, R_pl0=2.0, t0=0.5, t_ge=1.5)
    times = synthetic.default_times(gas, 4)
    np.testing.assert_allclose(times, [0.0, 0.5, 1.5, 2.5])  # t_end = t_ge + 2 * 0.5 Myr
    s = synthetic.write_series(
        tmp_path / "run",
        layout="starforge",
        gas=gas,
        stars={"M_star": 30.0},
        times_myr=times,
        seed=1,
        n_gas=1000,
        double=True,
    )
    a = starforge.read_snapshot(s.paths[0], engine="h5py")
    b = starforge.read_snapshot(s.paths[3], engine="h5py")
    np.testing.assert_array_equal(a.gas.position, b.gas.position)
    np.testing.assert_array_equal(b.gas.velocity, 0.0)
    r = np.linalg.norm(a.gas.position - s.center, axis=1)
    np.testing.assert_allclose(a.gas.density, plummer.density(r, 2000.0, 2.0), rtol=1e-13)
    assert a.gas.mass.sum() == pytest.approx(2000.0, rel=1e-13)


def test_write_series_rejects_bad_arguments(tmp_path, gas_model):
    kw = {"gas": gas_model, "stars": synthetic.StarFormation(M_star=20.0), "seed": 0, "n_gas": 100}
    with pytest.raises(ValueError, match="layout must be one of"):
        synthetic.write_series(tmp_path / "a", layout="gadget", times_myr=[1, 2], **kw)
    with pytest.raises(ValueError, match="strictly increasing"):
        synthetic.write_series(tmp_path / "a", layout="starforge", times_myr=[2, 1], **kw)
    with pytest.raises(ValueError, match=r"box_size_pc = 10\.0 does not hold"):
        synthetic.write_series(
            tmp_path / "a", layout="starforge", times_myr=[1, 2], box_size_pc=10.0, **kw
        )
    assert not list(tmp_path.iterdir())  # nothing left behind


@pytest.fixture(scope="module")
def torch_series(tmp_path_factory, gas_model):
    times = synthetic.default_times(gas_model, 4)
    return synthetic.write_series(
        tmp_path_factory.mktemp("torch") / "run",
        layout="torch",
        gas=gas_model,
        stars=synthetic.StarFormation(M_star=40.0),
        times_myr=times,
        seed=5,
        torch_options={"max_level": 2},
    )


def test_torch_layout_round_trip(torch_series):
    s = SnapshotSeries.open(torch_series.directory)
    assert s.code == "torch" and len(s) == 4
    np.testing.assert_allclose(s.times_myr, torch_series.times_myr, atol=1e-9)
    assert s.t0_index == 1
    snap = s[2]
    exp = synthetic.stars_at(
        torch_series.births, torch_series.times_myr, 2, center=torch_series.center
    )
    order = np.argsort(snap.stars.id)
    np.testing.assert_array_equal(snap.stars.id[order], exp.id)
    np.testing.assert_allclose(snap.stars.position[order], exp.position, rtol=1e-12)
    np.testing.assert_allclose(snap.stars.velocity[order], exp.velocity, rtol=1e-12)
    np.testing.assert_allclose(snap.stars.mass[order], exp.mass, rtol=1e-12)
    assert snap.sinks is not None and snap.sinks.n == 3
    # grid gas: the Plummer mass inside the box, to discretisation accuracy
    assert snap.gas.mass.sum() == pytest.approx(1.4e4, rel=0.05)


def test_torch_and_starforge_mixed(tmp_path, torch_series, single):
    d = tmp_path / "mixed"
    shutil.copytree(torch_series.directory, d)
    shutil.copy(single.paths[0], d / "snapshot_000.hdf5")
    with pytest.raises(
        SnapshotError,
        match=r"more than one code in one directory \(starforge: "
        r"snapshot_000\.hdf5; torch: torch_hdf5_plt_cnt",
    ):
        SnapshotSeries.open(d)
    s = SnapshotSeries.open(d, code="starforge")  # an explicit code reads only its files
    assert len(s) == 1
