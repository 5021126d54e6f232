"""SnapshotSeries: discovery, ordering by header time, t0, lazy reads, provenance; CLI."""

import json
import shutil

import numpy as np
import pytest

from dcaf_extract.cli import main as cli_main
from dcaf_extract.snapshot.series import SnapshotSeries

from .conftest import N_GAS


def test_series_of_single_files(single, times):
    s = SnapshotSeries.open(single.directory)
    assert s.code == "starforge"
    assert len(s) == 6
    np.testing.assert_allclose(s.times_myr, times, atol=1e-12)
    assert s.paths == single.paths
    assert s.t0_index == 1
    assert s.t0_myr == pytest.approx(1.0, abs=1e-12)
    info = s.file_info()
    assert [i["path"] for i in info] == [str(p.resolve()) for p in single.paths]
    assert all(i["size"] == p.stat().st_size for i, p in zip(info, single.paths, strict=True))


def test_series_orders_by_time_not_name(tmp_path, single, times, rng):
    """Odd, shuffled names: order comes from the header times."""
    names = [
        "zz_first.hdf5",
        "b.hdf5",
        "cloud-7.h5",
        "a_late.hdf5",
        "snapshot_999.hdf5",
        "000.hdf5",
    ]
    perm = rng.permutation(6)
    for name, k in zip(names, perm, strict=True):
        shutil.copy(single.paths[k], tmp_path / name)
    (tmp_path / "notes.txt").write_text("not a snapshot")
    s = SnapshotSeries.open(tmp_path)
    np.testing.assert_allclose(s.times_myr, times, atol=1e-12)
    expected = [tmp_path / names[int(np.nonzero(perm == k)[0][0])] for k in range(6)]
    assert s.paths == expected
    assert s.t0_index == 1
    snap = s[4]
    assert snap.time == pytest.approx(times[4], abs=1e-12)
    assert snap.path == expected[4]
    assert snap.stars.n == np.sum(single.births.t_birth <= times[4] + 1e-9)


def test_series_multi_file_and_lazy_iteration(multi, times):
    s = SnapshotSeries.open(multi.directory, center=(1.0, 2.0, 3.0))
    assert [p.name for p in s.paths] == [f"snapdir_{i:03d}" for i in range(6)]
    assert len(s.file_info()) == 18  # 3 files per snapshot
    seen = []
    for snap in s:
        seen.append(snap.time)
        np.testing.assert_array_equal(snap.center, [1.0, 2.0, 3.0])
        assert snap.gas.n == N_GAS
    np.testing.assert_allclose(seen, times, atol=1e-12)
    assert s[-1].time == pytest.approx(times[-1])
    with pytest.raises(IndexError):
        s[6]


def test_t0_later_when_first_snapshots_lack_stars(tmp_path, single):
    for k in (0, 1, 2):  # drop the t0 snapshot: t0 moves to the next one with stars
        if k != 1:
            shutil.copy(single.paths[k], tmp_path / single.paths[k].name)
    s = SnapshotSeries.open(tmp_path)
    assert len(s) == 2 and s.t0_index == 1 and s.t0_myr == pytest.approx(3.0)


def test_info_json(single, capsys):
    assert cli_main(["info", str(single.directory), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    b = single.births
    expected_n = [int(np.sum(b.t_birth <= t + 1e-9)) for t in single.times_myr]
    expected_m = [float(np.sum(b.mass[b.t_birth <= t + 1e-9])) for t in single.times_myr]
    assert out["code"] == "starforge"
    assert out["n_snapshots"] == 6
    np.testing.assert_allclose(out["times_myr"], single.times_myr, atol=1e-12)
    assert out["t0_myr"] == pytest.approx(1.0)
    assert out["n_gas"] == [N_GAS] * 6
    assert out["n_stars"] == expected_n
    np.testing.assert_allclose(out["gas_mass_msun"], 1.4e4, rtol=2e-7)
    np.testing.assert_allclose(out["star_mass_msun"], expected_m, rtol=2e-7)
    assert out["star_mass_msun"][-1] == pytest.approx(200.0, abs=b.mass.max())


def test_info_text(single, capsys):
    assert cli_main(["info", str(single.directory)]) == 0
    text = capsys.readouterr().out
    assert "6 starforge snapshots" in text
    assert "t0 (first star): 1 Myr (snapshot 1)" in text
    assert text.count("snapshot_00") == 6


def test_synth_cli_and_refusal(tmp_path, capsys):
    out = tmp_path / "run"
    args = [
        "synth",
        str(out),
        "--n-gas",
        "1500",
        "--n-snapshots",
        "4",
        "--M-star",
        "60",
        "--layout",
        "starforge-multi",
        "--n-files",
        "2",
        "--seed",
        "3",
    ]
    assert cli_main(args) == 0
    assert "wrote 4 starforge-multi snapshots" in capsys.readouterr().out
    assert sorted(p.name for p in out.iterdir()) == [
        "dcaf_synthetic.json",
        "snapdir_000",
        "snapdir_001",
        "snapdir_002",
        "snapdir_003",
    ]
    truth = json.loads((out / "dcaf_synthetic.json").read_text())
    assert truth["seed"] == 3 and truth["gas_model"]["M0"] == 1.4e4
    s = SnapshotSeries.open(out)
    assert s.t0_index == 1 and s.t0_myr == pytest.approx(1.0)
    before = (out / "snapdir_002" / "snapshot_002.1.hdf5").read_bytes()
    # refuses a non-empty directory, leaves it untouched
    assert cli_main(args) == 1
    assert "not empty" in capsys.readouterr().err
    assert (out / "snapdir_002" / "snapshot_002.1.hdf5").read_bytes() == before
    # same seed, --overwrite: identical files (seeded)
    assert cli_main([*args, "--overwrite"]) == 0
    assert (out / "snapdir_002" / "snapshot_002.1.hdf5").read_bytes() == before
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temp left
