"""Convergence of the Bridge step rule: halving every step changes R_h(t) less than the
realization-to-realization scatter (docs/method.md section 2.3.4).

Gradual formation of 120 equal-mass stars in a collapsing then expanding
parameterised gas (t_ge = 1 Myr, t_exp = 0.5 Myr), 6 seeds, to 3 Myr. Run A
uses the "auto" rule (eta 0.1, dt_max = dt_output); run B halves eta and
dt_max, which halves every Bridge step exactly. Over the outputs with at
least 20 stars, with S(t) the standard deviation of R_h(A) over the seeds:

- the ensemble mean moves by less than the scatter, |<R_h(B)> - <R_h(A)>| < S;
- up to 1.5 Myr (formation and the start of the expansion) the RMS over seeds
  of R_h(B) - R_h(A) is below S / 2. Later the same-seed difference grows to
  the level of S whatever the step (halving it once more changes it as much):
  that is the N-body problem's chaos amplifying any perturbation, not a step
  error, so the later comparison is the ensemble one.

About 40 s (12 runs of 3 s), hence ``slow``.
"""

import numpy as np
import pytest

from dcaf_sim import measure
from dcaf_sim.config import RunConfig
from dcaf_sim.run import run_model
from dcaf_sim.run.runfile import read_run

pytestmark = [pytest.mark.amuse, pytest.mark.slow]

SEEDS = (21, 22, 23, 24, 25, 26)


def _config(seed, *, eta, dt_max):
    return RunConfig.from_dict(
        {
            "gas": {
                "law": "parameterized",
                "M0": 1500.0,
                "R_pl0": 1.0,
                "t_ge": 1.0,
                "t_exp": 0.5,
                "F_ret_max": 2.5,
            },
            "stars": {"start": "gradual", "n_stars": 120, "imf": "equal", "mass_total": 300.0},
            "run": {
                "t_end": 3.0,
                "dt_output": 0.25,
                "seed": seed,
                "eta_bridge": eta,
                "dt_bridge_max": dt_max,
            },
        }
    )


def _half_mass_radii(path):
    data = read_run(path)
    out = []
    for i in range(data.n_outputs):
        s = data.snapshot(i)
        if len(s["id"]) < 20:
            out.append(np.nan)
            continue
        c = measure.density_center(s["position"], s["mass"])
        out.append(measure.half_mass_radius(s["position"], s["mass"], c))
    return np.array(out), data.steps["dt_bridge"]


def test_halving_the_bridge_step_changes_rh_less_than_the_scatter(tmp_path):
    coarse, fine = [], []
    for seed in SEEDS:
        r_a, dt_a = _half_mass_radii(
            run_model(_config(seed, eta=0.1, dt_max=0.25), tmp_path / f"a{seed}.h5")
        )
        r_b, dt_b = _half_mass_radii(
            run_model(_config(seed, eta=0.05, dt_max=0.125), tmp_path / f"b{seed}.h5")
        )
        np.testing.assert_array_equal(dt_b, 0.5 * dt_a)  # every step halved
        coarse.append(r_a)
        fine.append(r_b)
    coarse, fine = np.array(coarse), np.array(fine)
    times = np.arange(coarse.shape[1]) * 0.25
    ok = ~np.isnan(coarse[0])
    assert ok.sum() >= 8
    scatter = np.std(coarse[:, ok], axis=0, ddof=1)
    shift = np.abs(fine[:, ok].mean(axis=0) - coarse[:, ok].mean(axis=0))
    assert np.all(shift < scatter), (shift, scatter)
    early = times[ok] <= 1.5
    change = np.sqrt(np.mean((fine[:, ok] - coarse[:, ok]) ** 2, axis=0))
    assert np.all(change[early] < 0.5 * scatter[early]), (change, scatter)
