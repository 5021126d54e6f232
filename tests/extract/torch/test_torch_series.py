"""TORCH series as FLASH leaves them (the committed fixture tests/fixtures/torch_plt): plot
files without particle files before the first particle, particle files numbered on their
own counter, and every file named like a snapshot either read or reported."""

import inspect
import json
import os
import re
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest

from dcaf_extract.cli import build_parser
from dcaf_extract.cli import main as cli_main
from dcaf_extract.formats import torch as tf
from dcaf_extract.snapshot import SnapshotError
from dcaf_extract.snapshot.series import SnapshotSeries

FIXTURES = Path(__file__).resolve().parents[2] / "fixtures"
PLT = FIXTURES / "torch_plt"
CHK = FIXTURES / "torch_chk"


def _truth(directory):
    return json.loads((directory / "dcaf_synthetic.json").read_text())


@pytest.fixture
def run_dir(tmp_path):
    d = tmp_path / "run"
    shutil.copytree(PLT, d)
    return d


def _set_time(path, myr):
    with h5py.File(path, "r+") as f:
        table = f["real scalars"][...]
        k = [n.decode().strip() for n in table["name"]].index("time")
        table["value"][k] = myr * tf.MYR_S
        f["real scalars"][...] = table


def test_plot_files_before_the_first_particle_are_snapshots_without_stars():
    truth = _truth(PLT)
    assert truth["fixture"]["particle files removed (before the first particle)"] == [
        "torch_hdf5_part_0000",
        "torch_hdf5_part_0001",
    ]
    s = SnapshotSeries.open(PLT)
    assert len(s) == 5 and s.t0_index == 2 and s.t0_myr == pytest.approx(truth["t0_myr"])
    assert [s.member_options[p]["particle_file"] for p in s.paths[:2]] == [None, None]
    assert s.member_options[s.paths[2]]["particle_file"] == PLT / "torch_hdf5_part_0002"
    assert len(s.notes) == 1
    assert "2 plot files before the first particles have no particle file" in s.notes[0]
    for i in (0, 1):
        snap = s[i]
        assert snap.stars.n == 0 and snap.sinks.n == 0 and snap.gas.n == 64 * 512  # leaves
    later = s[3]
    b = truth["births"]
    assert later.stars.n == int(np.sum(np.asarray(b["t_birth_myr"]) <= later.time + 1e-9))
    assert later.sinks.n == truth["n_sinks"]
    assert [p.name for p in s.files(0)] == ["torch_hdf5_plt_cnt_0000", "stars0000.amuse"]


def test_info_says_so_once_and_run_extracts(tmp_path, capsys):
    assert cli_main(["info", str(PLT)]) == 0
    text = capsys.readouterr().out
    assert text.count("before the first particles have no particle file") == 1
    assert "t0 (first star): 1 Myr (snapshot 2)" in text
    out = tmp_path / "extract"
    assert cli_main(["run", str(PLT), "-o", str(out), "--no-progress"]) == 0
    from dcaf_extract.tables import read_benchmark

    bench = read_benchmark(out)
    assert bench["N_star"] == len(_truth(PLT)["births"]["id"])
    assert bench["t0_sim"] == pytest.approx(1.0, abs=1e-12)


def test_a_lost_particle_file_after_particles_is_an_error_naming_both(run_dir, capsys):
    (run_dir / "torch_hdf5_part_0003").unlink()
    with pytest.raises(
        SnapshotError,
        match=r"torch_hdf5_plt_cnt_0003: no particle file at its time t = 5 Myr \(expected "
        r"torch_hdf5_part_0003\), though torch_hdf5_plt_cnt_0002 already held particles.*"
        r"--star-source amuse",
    ):
        SnapshotSeries.open(run_dir)
    assert cli_main(["info", str(run_dir)]) == 1
    assert "torch_hdf5_part_0003" in capsys.readouterr().err
    # the way out it names: the stars from TORCH's AMUSE files
    assert cli_main(["info", str(run_dir), "--star-source", "amuse", "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    assert got["n_stars"][3] == SnapshotSeries.open(PLT).n_stars(3)


def test_particle_files_on_their_own_counter_pair_by_time(run_dir):
    """FLASH counts particle files it wrote: the first one can be _part_0000 beside
    _plt_cnt_0002. The time, not the number, pairs them."""
    for k in (2, 3, 4):
        os.replace(run_dir / f"torch_hdf5_part_{k:04d}", run_dir / f"torch_hdf5_part_{k - 2:04d}")
    s = SnapshotSeries.open(run_dir)
    ref = SnapshotSeries.open(PLT)
    assert [s.member_options[p]["particle_file"] for p in s.paths] == [
        None,
        None,
        run_dir / "torch_hdf5_part_0000",
        run_dir / "torch_hdf5_part_0001",
        run_dir / "torch_hdf5_part_0002",
    ]
    for i in range(len(s)):
        np.testing.assert_array_equal(s.read_stars(i).stars.id, ref.read_stars(i).stars.id)
        assert s.n_stars(i) == ref.n_stars(i)
    # a plot file read on its own finds its particle file by time too
    snap = tf.read_stars(run_dir / "torch_hdf5_plt_cnt_0003")
    assert snap.meta["particle_file"] == str(run_dir / "torch_hdf5_part_0001")


def test_particle_file_at_no_plot_time_is_ignored(run_dir):
    stray = run_dir / "torch_hdf5_part_0009"
    shutil.copy(run_dir / "torch_hdf5_part_0004", stray)
    _set_time(stray, 20.0)
    s = SnapshotSeries.open(run_dir)
    assert len(s) == 5
    reasons = {ig.path.name: ig.reason for ig in s.ignored}
    assert reasons["torch_hdf5_part_0009"] == (
        "particle file at t = 20 Myr: no plot file at that time"
    )


def test_particle_file_without_particles_is_no_particles(run_dir):
    """FLASH with particles on but none yet writes localnp and no particle table."""
    with h5py.File(run_dir / "torch_hdf5_part_0000", "w") as f:
        with h5py.File(run_dir / "torch_hdf5_plt_cnt_0000", "r") as g:
            for name in ("real scalars", "integer scalars", "real runtime parameters"):
                g.copy(name, f)
            f["localnp"] = np.zeros(g["node type"].shape[0], dtype=np.int32)
    s = SnapshotSeries.open(run_dir)
    assert s.member_options[s.paths[0]]["particle_file"] == run_dir / "torch_hdf5_part_0000"
    assert s[0].stars.n == 0 and s[0].sinks.n == 0
    assert "1 plot file before the first particles has no particle file" in s.notes[0]


@pytest.mark.parametrize("which", ["plot", "particle"])
def test_unreadable_files_stop_the_series(run_dir, which):
    name = "torch_hdf5_plt_cnt_0003" if which == "plot" else "torch_hdf5_part_0003"
    path = run_dir / name
    path.write_bytes(path.read_bytes()[:2000])
    with pytest.raises(SnapshotError, match=rf"{name}: .*named like the torch snapshots"):
        SnapshotSeries.open(run_dir)


def test_dangling_plot_file_link(run_dir):
    os.symlink(run_dir / "nowhere", run_dir / "torch_hdf5_plt_cnt_0005")
    with pytest.raises(
        SnapshotError, match=r"torch_hdf5_plt_cnt_0005: dangling symbolic link to .*nowhere"
    ):
        SnapshotSeries.open(run_dir)


def test_checkpoints_beside_plot_files_are_listed(run_dir):
    shutil.copy(CHK / "torch_hdf5_chk_0001", run_dir / "torch_hdf5_chk_0001")
    (run_dir / "flash.par").write_text("basenm = 'torch_'\n")
    s = SnapshotSeries.open(run_dir)
    assert len(s) == 5 and all("plt_cnt" in p.name for p in s.paths)
    reasons = {ig.path.name: ig.reason for ig in s.ignored}
    assert reasons["torch_hdf5_chk_0001"] == "checkpoint (the plot files are the series)"
    assert reasons["flash.par"].startswith("not a FLASH plot, particle or checkpoint file")


def test_checkpoint_fixture():
    truth = _truth(CHK)
    s = SnapshotSeries.open(CHK)
    np.testing.assert_allclose(s.times_myr, truth["times_myr"], atol=1e-12)
    snap = s[2]
    assert snap.meta["kind"] == "chk" and snap.meta["precision"] == "float64"
    assert snap.stars.n == len(truth["births"]["id"]) and snap.sinks.n == truth["n_sinks"]
    assert s.notes == []


def _suggested_options(message):
    """The command-line options and Python keywords an error message suggests."""
    cli = set(re.findall(r"(?<![\w-])--([a-z][a-z-]+)", message))
    python = set(re.findall(r"\b([a-z_]+)=['\"(.]", message))
    return cli, python


def test_every_option_an_error_suggests_exists_on_the_cli_and_in_python(run_dir, tmp_path):
    messages = []
    (run_dir / "torch_hdf5_part_0003").unlink()
    for directory in (run_dir, tmp_path / "empty"):
        Path(directory).mkdir(exist_ok=True)
        with pytest.raises(SnapshotError) as e:
            SnapshotSeries.open(directory)
        messages.append(str(e.value))
    suggested_cli, suggested_py = set(), set()
    for m in messages:
        cli, py = _suggested_options(m)
        suggested_cli |= cli
        suggested_py |= py
    assert {"star-source", "code", "field-map"} <= suggested_cli
    parser = build_parser()
    sub = parser._subparsers._group_actions[0].choices
    for command in ("info", "run"):
        known = {s.lstrip("-") for a in sub[command]._actions for s in a.option_strings}
        assert suggested_cli <= known, (command, suggested_cli - known)
    keywords = set(inspect.signature(SnapshotSeries.open).parameters)
    assert suggested_py <= keywords
    assert {o.replace("-", "_") for o in suggested_cli} <= keywords
