"""RUN.h5 layout: create, append atomically, read back (the layout of dcaf_sim.run.runfile)."""

import json

import h5py
import numpy as np
import pytest

from dcaf_sim.gas.background import StaticPlummer
from dcaf_sim.run import runfile


def _output(k, n, rng):
    return {
        "index": k,
        "time_myr": 0.25 * k,
        "M_pl": 300.0,
        "R_pl": 1.0,
        "id": np.arange(n),
        "mass": rng.uniform(0.1, 2, n),
        "t_birth": np.sort(rng.uniform(0, 0.25 * k, n)),
        "position": rng.normal(size=(n, 3)),
        "velocity": rng.normal(size=(n, 3)),
        "energy": {f: float(k + i) for i, f in enumerate(runfile.ENERGY_FIELDS)},
    }


def test_round_trip(tmp_path, rng):
    path = tmp_path / "RUN.h5"
    bg = StaticPlummer(300.0, 1.0)
    runfile.create_run(
        path,
        attrs={
            "config": {"run": {"seed": 3}},
            "model": {"SFE": 0.25},
            "background": bg.to_dict(),
            "seed": 3,
            "integrator": "ph4",
            "integrator_parameters": {"code": "ph4"},
        },
    )
    outs = [_output(k, 5 + k, rng) for k in range(3)]
    runfile.append_outputs(path, outs[:2], steps=[(0.0, 2.0**-6)])
    runfile.append_outputs(
        path,
        outs[2:],
        steps=[(0.25, 2.0**-5)],
        checkpoint={
            "time_myr": 0.5, "snapshot": 2, "work_background": 1.5, "energy_added": -3.0,
            "n_entered": 7,
        },
        complete=True,
    )  # fmt: skip
    assert sorted(p.name for p in tmp_path.iterdir()) == ["RUN.h5"]  # no temporaries left
    data = runfile.read_run(path)
    assert data.complete and data.n_outputs == 3
    np.testing.assert_array_equal(data.times, [0.0, 0.25, 0.5])
    assert data.config == {"run": {"seed": 3}} and data.model == {"SFE": 0.25}
    assert data.integrator_parameters == {"code": "ph4"}
    assert data.background == bg
    snap = data.snapshot(2)
    for key in ("id", "mass", "t_birth", "position", "velocity"):
        np.testing.assert_array_equal(snap[key], outs[2][key])
    assert snap["time_myr"] == 0.5 and snap["M_pl"] == 300.0
    np.testing.assert_array_equal(data.energy["kinetic"], [0.0, 1.0, 2.0])
    np.testing.assert_array_equal(data.energy["total_error"], [6.0, 7.0, 8.0])
    np.testing.assert_array_equal(data.steps["dt_bridge"], [2.0**-6, 2.0**-5])
    ck = runfile.read_checkpoint(path)
    assert ck["n_entered"] == 7 and ck["work_background"] == 1.5
    np.testing.assert_array_equal(ck["position"], outs[2]["position"])
    with h5py.File(path) as f:
        assert f.attrs["format"] == "dcaf-run" and f.attrs["format_version"] == 1
        assert json.loads(f.attrs["model"]) == {"SFE": 0.25}
        assert f["snapshots/000002/position"].dtype == np.float64


def test_failed_append_leaves_file_unchanged(tmp_path, rng):
    path = tmp_path / "RUN.h5"
    runfile.create_run(path, attrs={"config": {}})
    runfile.append_outputs(path, [_output(0, 3, rng)])
    before = path.read_bytes()
    bad = _output(1, 3, rng)
    bad["position"] = np.zeros((2, 2))  # wrong shape: fails half-way through the write
    with pytest.raises(ValueError):
        runfile.append_outputs(path, [bad])
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["RUN.h5"]


def test_not_a_run_file(tmp_path):
    with pytest.raises(runfile.RunFileError, match="does not exist"):
        runfile.read_run(tmp_path / "none.h5")
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f.attrs["x"] = 1
    with pytest.raises(runfile.RunFileError, match="not a D-CAF run file"):
        runfile.read_run(other)
    (tmp_path / "text.h5").write_text("hello")
    with pytest.raises(runfile.RunFileError, match="not a readable HDF5"):
        runfile.read_run(tmp_path / "text.h5")
