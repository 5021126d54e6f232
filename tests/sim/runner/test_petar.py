"""Runs with PeTar: gradual formation whose first births come one at a time."""

import numpy as np
import pytest

from dcaf_sim.run import run_model, runfile

pytestmark = [pytest.mark.amuse, pytest.mark.petar]


def _slow_formation(integrator):
    """8 stars of 1 Msun born over 2 Myr in 300 Msun of gas: the first Bridge steps hold one."""
    return {
        "gas": {
            "model": "parameterized",
            "M0": 300.0,
            "R_pl0": 1.0,
            "t_ge": 2.0,
            "t_exp": 0.5,
            "F_ret_max": 2.0,
        },
        "stars": {"start": "gradual", "n_stars": 8, "imf": "equal", "mass_total": 8.0},
        "run": {"t_end": 3.0, "dt_output": 0.25, "seed": 1, "integrator": integrator},
    }


@pytest.fixture(scope="module")
def slow_runs(tmp_path_factory):
    out = tmp_path_factory.mktemp("slow")
    return {
        name: runfile.read_run(run_model(_slow_formation(name), out / f"{name}.h5"))
        for name in ("petar", "ph4")
    }


def test_single_first_births_run_on_petar(slow_runs):
    petar, ph4 = slow_runs["petar"], slow_runs["ph4"]
    assert petar.complete and ph4.complete
    counts = [len(petar.snapshot(i)["id"]) for i in range(petar.n_outputs)]
    assert counts[2] == 1 and counts[3] == 2 and counts[-1] == 8  # one star alone, then more
    assert counts == [len(ph4.snapshot(i)["id"]) for i in range(ph4.n_outputs)]
    # The gas dominates (300 vs 8 Msun): both codes integrate the same orbits; they differ
    # by the softening (ph4 0.005 pc, PeTar none) and their truncation errors, measured at
    # most 1.4e-3 pc and 1.6e-3 km/s over the run.
    for i in range(petar.n_outputs):
        a, b = petar.snapshot(i), ph4.snapshot(i)
        np.testing.assert_array_equal(a["id"], b["id"])
        np.testing.assert_allclose(a["position"], b["position"], rtol=0, atol=1e-2)
        np.testing.assert_allclose(a["velocity"], b["velocity"], rtol=0, atol=1e-2)
    # the energy budget closes as well as ph4's (the error is the Bridge splitting's)
    err_p = np.asarray(petar.energy["total_error"])
    err_h = np.asarray(ph4.energy["total_error"])
    assert np.max(np.abs(err_p)) < 2e-4
    np.testing.assert_allclose(err_p, err_h, rtol=0, atol=1e-6)


def test_petar_parameters_are_derived_anew_for_each_segment(slow_runs):
    """docs/method.md section 2.3.1: PeTar's rule on the stars each segment holds."""
    import json

    from dcaf_sim.integrators.petar_parameters import petar_parameters

    run = slow_runs["petar"]
    segments = json.loads(run.attrs["integrator_segments"])
    # first stars enter at 0.5 Myr; checkpoints every 8 outputs of 0.25 Myr: 2 Myr
    assert [s["t_start_myr"] for s in segments][1:] == [2.0]
    assert 0.25 < segments[0]["t_start_myr"] <= 0.5
    # the second segment: the 8 stars as they are at 2 Myr, steps no longer than its Bridge steps
    at_2 = run.snapshot(8)
    dt = np.asarray(run.steps["dt_bridge"])[8:]
    expect = petar_parameters(at_2["mass"], at_2["position"], at_2["velocity"], dt_max=dt.min())
    assert segments[1]["r_out_pc"] == pytest.approx(expect.r_out, rel=1e-12)
    assert segments[1]["dt_soft_myr"] == expect.dt_soft
    assert segments[1]["derived_from"]["n_stars"] == 8
    # the first: all 8 stars at birth (all born before 2 Myr), a different cluster
    assert segments[0]["derived_from"]["n_stars"] == 8
    assert segments[0]["r_out_pc"] != pytest.approx(segments[1]["r_out_pc"], rel=1e-3)
    assert json.loads(run.attrs["integrator_parameters"])["r_out_pc"] == segments[1]["r_out_pc"]
