"""TORCH read_summary / read_n_stars (h5py only) against the full read; info without yt."""

import json
import subprocess
import sys

import numpy as np
import pytest

from dcaf_extract import synthetic
from dcaf_extract.formats import torch as tf
from dcaf_extract.snapshot.series import SnapshotSeries


@pytest.fixture(scope="module")
def series_dir(tmp_path_factory):
    gas = synthetic.benchmark_gas()
    return synthetic.write_series(
        tmp_path_factory.mktemp("torch-summary") / "run",
        layout="torch",
        gas=gas,
        stars=synthetic.StarFormation(M_star=40.0),
        times_myr=synthetic.default_times(gas, 3),
        seed=3,
        torch_options={"max_level": 2},
    )


@pytest.mark.parametrize("star_source", ["particles", "amuse"])
def test_summary_equals_full_read(series_dir, star_source):
    for path in series_dir.paths:
        full = tf.read_snapshot(path, engine="h5py", star_source=star_source)
        q = tf.read_summary(path, star_source=star_source)
        assert q["n_gas"] == full.gas.n
        assert q["n_stars"] == full.stars.n == tf.read_n_stars(path, star_source=star_source)
        assert q["n_sinks"] == full.sinks.n
        assert q["gas_mass_msun"] == pytest.approx(full.gas.mass.sum(), rel=1e-6)
        assert q["star_mass_msun"] == pytest.approx(full.stars.mass.sum(), rel=1e-12, abs=0)
        assert q["time_myr"] == full.time
        np.testing.assert_array_equal(q["center_pc"], full.center)
    first = tf.read_summary(series_dir.paths[0])
    assert first["n_stars"] == 0 and first["star_mass_msun"] == 0.0
    assert tf.read_summary(series_dir.paths[-1])["n_stars"] > 0


def test_summary_counts_leaf_cells_only(series_dir):
    """Parent blocks hold restricted copies: counting them would overstate the mass."""
    import h5py

    path = series_dir.paths[1]
    with h5py.File(path, "r") as f:
        node = f["node type"][:]
        ncell = int(np.prod(f["dens"].shape[1:]))
    assert np.any(node != 1)  # the hierarchy has parents
    q = tf.read_summary(path)
    assert q["n_gas"] == int(np.sum(node == 1)) * ncell < len(node) * ncell
    # yt's FLASH frontend (masks covered cells) agrees
    full_yt = tf.read_snapshot(path, engine="yt")
    assert q["n_gas"] == full_yt.gas.n
    assert q["gas_mass_msun"] == pytest.approx(full_yt.gas.mass.sum(), rel=1e-6)


def test_t0_from_counts_without_full_reads(series_dir, monkeypatch):
    monkeypatch.setattr(
        tf, "read_snapshot", lambda *a, **k: pytest.fail("t0 read a whole snapshot")
    )
    s = SnapshotSeries.open(series_dir.directory)
    assert s.code == "torch"
    assert s.t0_index == 1
    assert s.n_stars(2) == int(np.sum(series_dir.births.t_birth <= s.times_myr[2] + 1e-9))


def test_info_json_does_not_import_yt(series_dir):
    code = (
        "import json, sys\n"
        "from dcaf_extract.cli import main\n"
        f"rc = main(['info', {str(series_dir.directory)!r}, '--json'])\n"
        "assert rc == 0\n"
        "sys.stderr.write('YT_LOADED=%s' % ('yt' in sys.modules))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120
    )
    assert "YT_LOADED=False" in out.stderr
    info = json.loads(out.stdout)
    assert info["code"] == "torch" and info["n_snapshots"] == 3
    assert info["t0_myr"] == pytest.approx(float(series_dir.times_myr[1]), abs=1e-9)
    full = [tf.read_snapshot(p, engine="h5py") for p in series_dir.paths]
    assert info["n_gas"] == [s.gas.n for s in full]
    assert info["n_stars"] == [s.stars.n for s in full]
    np.testing.assert_allclose(info["gas_mass_msun"], [s.gas.mass.sum() for s in full], rtol=1e-6)
    np.testing.assert_allclose(
        info["star_mass_msun"], [s.stars.mass.sum() for s in full], rtol=1e-12
    )
