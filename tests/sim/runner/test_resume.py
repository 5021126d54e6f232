"""Checkpoints: an interrupted run resumes and ends exactly like an uninterrupted one."""

import os
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest

from dcaf_sim.config import RunConfig
from dcaf_sim.run import run_model, runfile

pytestmark = pytest.mark.amuse


def _config(**run):
    return RunConfig.from_dict(
        {
            "gas": {
                "law": "parameterized",
                "M0": 300.0,
                "R_pl0": 1.0,
                "t_ge": 0.5,
                "t_exp": 0.5,
                "F_ret_max": 2.0,
            },
            "stars": {"start": "gradual", "n_stars": 80, "imf": "kroupa"},
            "run": {"t_end": 1.0, "dt_output": 0.125, "seed": 3, "checkpoint_every": 3, **run},
        }
    )


def _assert_identical(a, b):
    a, b = runfile.read_run(a), runfile.read_run(b)
    assert a.complete and b.complete
    np.testing.assert_array_equal(a.times, b.times)
    for i in range(a.n_outputs):
        sa, sb = a.snapshot(i), b.snapshot(i)
        for key in ("id", "mass", "t_birth", "position", "velocity"):
            np.testing.assert_array_equal(sa[key], sb[key])  # bitwise: the restart is exact
    for key, value in a.energy.items():
        np.testing.assert_array_equal(value, b.energy[key])
    return a


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    path = tmp_path_factory.mktemp("ref") / "ref.h5"
    return run_model(_config(), path)


def test_resume_after_stop_is_exact(tmp_path, reference):
    path = tmp_path / "run.h5"
    run_model(_config(), path, stop_after_outputs=5)
    partial = runfile.read_run(path)
    assert not partial.complete
    np.testing.assert_array_equal(partial.times, [0.0, 0.125, 0.25, 0.375])  # last checkpoint
    assert runfile.read_checkpoint(path)["snapshot"] == 3
    run_model(_config(), path)
    data = _assert_identical(reference, path)
    assert len(data.snapshot(-1)["id"]) == 80 and data.snapshot(2)["id"].size < 80


def test_resume_after_kill_is_exact(tmp_path, reference):
    """SIGKILL the whole process group (run + ph4 worker) after a checkpoint, then resume."""
    path = tmp_path / "killed.h5"
    code = (
        "import sys, json; from dcaf_sim.config import RunConfig; from dcaf_sim.run import "
        "run_model; from dcaf_sim.amuse_env import silence_citation_banner; "
        "silence_citation_banner(); "
        "run_model(RunConfig.from_dict(json.loads(sys.argv[1])), sys.argv[2])"
    )
    import json

    d = _config(checkpoint_every=2).to_dict()
    proc = subprocess.Popen(
        [sys.executable, "-c", code, json.dumps(d), str(path)], start_new_session=True
    )
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and proc.poll() is None:
            try:
                ck = runfile.read_checkpoint(path)
            except (runfile.RunFileError, OSError):
                ck = None
            if ck is not None and ck["snapshot"] >= 2:
                break
            time.sleep(0.05)
        if proc.poll() is not None:
            pytest.fail("the run ended before it could be killed")
        os.killpg(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    killed = runfile.read_run(path)
    assert not killed.complete and killed.n_outputs >= 3
    run_model(RunConfig.from_dict(d), path)  # resumes (and removes a stale temporary, if any)
    ref2 = tmp_path / "ref2.h5"
    run_model(RunConfig.from_dict(d), ref2)  # same checkpoint cadence as the killed run
    _assert_identical(ref2, path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["killed.h5", "ref2.h5"]


def test_complete_run_is_left_alone(tmp_path, reference):
    before = reference.read_bytes()
    run_model(_config(), reference)
    assert reference.read_bytes() == before


def test_other_config_or_file_is_refused(tmp_path, reference):
    with pytest.raises(ValueError, match="different config"):
        run_model(_config(seed=4), reference)
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f.attrs["x"] = 1
    with pytest.raises(runfile.RunFileError, match="not a D-CAF run file"):
        run_model(_config(), other)
    with h5py.File(other) as f:
        assert dict(f.attrs) == {"x": 1}


def test_ctrl_c_mid_step_checkpoints_the_last_output(tmp_path, reference, monkeypatch):
    """KeyboardInterrupt inside a Bridge step: the checkpoint is the last finished output."""
    from dcaf_sim.run import model as run_module

    calls = {"n": 0}
    original = run_module.StepHook.evolve_model

    def interrupting(self, tend, timestep=None):
        calls["n"] += 1
        original(self, tend, timestep)
        if calls["n"] == 10:  # mid-interval, after the hook booked work and maybe new stars
            raise KeyboardInterrupt

    monkeypatch.setattr(run_module.StepHook, "evolve_model", interrupting)
    path = tmp_path / "ctrl_c.h5"
    with pytest.raises(KeyboardInterrupt):
        run_model(_config(), path)
    monkeypatch.setattr(run_module.StepHook, "evolve_model", original)
    data = runfile.read_run(path)
    ck = runfile.read_checkpoint(path)
    assert not data.complete and ck["snapshot"] == data.n_outputs - 1
    i = ck["snapshot"]
    assert ck["work_background"] == data.energy["work_background"][i]
    assert ck["energy_added"] == data.energy["energy_added"][i]
    assert ck["n_entered"] == len(data.snapshot(i)["id"])
    run_model(_config(), path)  # resumes from there and completes
    done = runfile.read_run(path)
    ref = runfile.read_run(reference)
    assert done.complete and done.n_outputs == ref.n_outputs
    assert np.max(np.abs(done.energy["total_error"])) < 1e-3


def test_late_first_star_across_checkpoints(tmp_path):
    """Formation starting after two checkpoints: the empty outputs are written too, and a
    resume from an empty checkpoint gives the same result."""
    d = _config(checkpoint_every=2).to_dict()
    d["stars"].update(t_form_start=0.6, t_form_end=0.9)
    cfg = RunConfig.from_dict(d)
    ref = run_model(cfg, tmp_path / "ref.h5")
    data = runfile.read_run(ref)
    assert data.complete and data.n_outputs == 9
    sizes = [len(data.snapshot(i)["id"]) for i in range(9)]
    assert sizes[:5] == [0] * 5 and sizes[-1] == 80
    assert np.all(data.energy["total"][:5] == 0.0)
    path = tmp_path / "resumed.h5"
    run_model(cfg, path, stop_after_outputs=3)  # checkpoint at output 2: no stars yet
    assert runfile.read_checkpoint(path)["n_entered"] == 0
    run_model(cfg, path)
    _assert_identical(ref, path)
