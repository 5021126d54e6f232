"""A run written before the [gas] keys were renamed resumes, and ends as a new run does."""

import shutil
from pathlib import Path

import numpy as np
import pytest

from dcaf_sim.config import load_config
from dcaf_sim.run import run_model
from dcaf_sim.run.runfile import read_run

pytestmark = pytest.mark.amuse

FIXTURE = Path(__file__).parents[2] / "fixtures" / "run_format1_tabulated"


def test_an_interrupted_run_in_the_former_names_resumes_exactly(tmp_path):
    folder = tmp_path / "old"
    shutil.copytree(FIXTURE, folder)
    before = read_run(folder / "RUN.h5")
    assert not before.complete and before.config["gas"]["model"] == "tabulated"
    assert before.background.law.after == "parameterized"  # its record, read in today's names
    config = load_config(folder / "CONFIG.toml")  # model = "tabulated", after = "model"
    resumed = read_run(run_model(config, folder / "RUN.h5"))
    fresh = read_run(run_model(config, tmp_path / "fresh.h5"))
    assert resumed.complete and resumed.n_outputs == fresh.n_outputs == 9
    np.testing.assert_array_equal(resumed.times, fresh.times)
    for i in (3, 8):  # the checkpoint the old code wrote, and the end
        a, b = resumed.snapshot(i), fresh.snapshot(i)
        np.testing.assert_array_equal(a["id"], b["id"])
        np.testing.assert_array_equal(a["position"], b["position"])
        np.testing.assert_array_equal(a["velocity"], b["velocity"])
    np.testing.assert_array_equal(resumed.background_table["R_pl"], fresh.background_table["R_pl"])
    np.testing.assert_array_equal(resumed.energy["total"], fresh.energy["total"])
