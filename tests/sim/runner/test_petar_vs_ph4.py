"""PeTar and ph4 on the four corners of the paper grid: statistically the same clusters.

Corners: SFE 0.05 and 0.5 times t_exp/t_ff 0.1 and 1.0 (t_ff 1 Myr, F_ret,max
2.5, as benchmarks/petar_vs_ph4.py), 40 Msun of stars, four realizations
each, both codes from the same seeds, to 5 Myr (the bound fraction is taken at
t_ge + 2 t_ff = 3 Myr). The two codes differ in more than their integrators
(ph4 softens at 0.005 pc, PeTar not at all, and chaos amplifies every
difference, so paired runs drift apart): what must agree is each corner's
ensemble. For R_h at t_ge, at t_ge + 2 t_ff and at the end, the bound
fraction and dR_h/dt, z = (mean_PeTar - mean_ph4) / sqrt((s_PeTar^2 +
s_ph4^2) / n) (Welch). With 4 + 4 realizations z follows a t distribution with
about 6 degrees of freedom (variance 1.5): the test asks that no |z| exceed 6
(a gross disagreement) and that the mean z^2 over the 20 (corner, quantity)
pairs stay below 4 (a systematic one of about 2 standard errors everywhere).
"""

import math

import numpy as np
import pytest

from dcaf_sim import grid
from dcaf_sim.grid import engine

pytestmark = [pytest.mark.amuse, pytest.mark.petar, pytest.mark.slow]

GRID = """
name = "corners-{code}"
realizations = 4
seed = 2026
[defaults]
M_star = 40.0
t_ge_over_tff = 1.0
eta_sigma = 0.3
eta_r = 0.5
kappa_sigma = 1.8
F_ret_max = 2.5
t_ff = 1.0
t_end = 5.0
[product]
SFE = [0.05, 0.5]
t_exp_over_tff = [0.1, 1.0]
[config.run]
integrator = "{code}"
"""


@pytest.fixture(scope="module")
def corners(tmp_path_factory):
    out = tmp_path_factory.mktemp("corners")
    client, close = engine.start_cluster(workers=2)
    results = {}
    try:
        for code in ("ph4", "petar"):
            f = out / f"{code}.toml"
            f.write_text(GRID.format(code=code))
            g = grid.load_grid(f)
            rep = engine.run_grid(g, out / code, client=client, progress=False)
            assert rep.ok, rep.failed
            for t in g.tasks():
                results.setdefault(t.model, {}).setdefault(code, []).append(rep.results[t.key])
    finally:
        close()
    return results


def _value(m, key):
    if key in ("R_h_ge_pc", "R_h_end_pc", "bound_fraction", "drdt_kms"):
        return m[key]
    # R_h at t_ge + 2 t_ff (3 Myr), the time of the bound fraction
    times, r_h = np.asarray(m["times_myr"]), np.asarray(m["R_h_pc"], float)
    return float(r_h[np.argmin(np.abs(times - m["bound_time_myr"]))])


QUANTITIES = ("R_h_ge_pc", "R_h_bound_pc", "R_h_end_pc", "bound_fraction", "drdt_kms")


def test_petar_and_ph4_clusters_are_statistically_consistent(corners):
    assert len(corners) == 4
    z = {}
    for model, by_code in corners.items():
        for key in QUANTITIES:
            p = np.array([_value(m, key) for m in by_code["petar"]], float)
            h = np.array([_value(m, key) for m in by_code["ph4"]], float)
            assert np.all(np.isfinite(p)) and np.all(np.isfinite(h)), (model, key)
            se = math.sqrt((p.var(ddof=1) + h.var(ddof=1)) / len(p))
            diff = p.mean() - h.mean()
            z[(model, key)] = diff / se if se > 0 else (0.0 if diff == 0 else math.inf)
    worst = max(z, key=lambda k: abs(z[k]))
    assert abs(z[worst]) < 6, (worst, z[worst], z)
    assert np.mean(np.square(list(z.values()))) < 4, z


def test_petar_energy_error_is_far_below_what_separates_realizations(corners):
    """The budget error shifts a bound cluster's R_h by about the same fraction (R ~ 1/|E|).

    So it must stay an order of magnitude below the relative scatter of R_h among
    the realizations of each corner (30-60 % here), and below 1 % in any case.
    Measured: up to 3.4e-3 for PeTar in the dense SFE 0.5 corners, where
    unsoftened close encounters make it, 2e-4 for ph4 (docs/benchmarks.md).
    """
    for model, by_code in corners.items():
        err = np.array([m["energy_error_max"] for m in by_code["petar"]])
        r_end = np.array([m["R_h_end_pc"] for m in by_code["petar"] + by_code["ph4"]])
        scatter = r_end.std(ddof=1) / r_end.mean()
        assert np.all(err < 1e-2) and np.all(err < 0.1 * scatter), (model, err, scatter)
        for code in ("petar", "ph4"):  # the bound-pair count is there for either code
            pairs = [m["bound_pairs"] for m in by_code[code]]
            assert all(isinstance(n, int) and n >= 0 for n in pairs), (model, code, pairs)
