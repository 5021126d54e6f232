"""Calibration of the bootstrap intervals (docs/method.md section 1.7) over many seeds.

48 seeded ideal synthetic series (20 000 gas particles, 16 snapshots, ~500 stars), each
bootstrapped with 100 resamples as ``dcaf-extract run`` does; the 68% interval must hold
the planted value in a band about 68% of the seeds. 48 seeds give a binomial standard
error of 0.067 on a coverage of 0.68. The band for each parameter is the measured
coverage of 200 seeds (docs/method.md section 1.7) widened by three standard errors of
48 seeds, and it excludes an interval that covers nothing or everything where that
would be wrong.
"""

import dataclasses

import numpy as np
import pytest

from dcaf_extract.bootstrap import calibration as bc

N_SEEDS = 48

#: parameter -> (lowest, highest) coverage allowed
BANDS = {
    # set by the gas and star noise: a calibrated 68%
    **dict.fromkeys(("R_pl0", "M0", "t_ff", "SFE", "M_gas_region_t0", "SFE_region"), (0.48, 0.88)),
    **dict.fromkeys(("R_pl_star", "sigma0", "eta_r", "eta_sigma"), (0.48, 0.88)),
    # a maximum-likelihood exponent of ~500 stars: the percentile interval is ~10% narrow
    "kappa_sigma": (0.40, 0.80),
    # the retention: the ideal series keeps the same particles in every snapshot, which
    # the independent resampling of each snapshot does not know: wider than needed
    **dict.fromkeys(("F_ret_max", "tau_col", "t_exp", "R_pl_ge"), (0.60, 1.0)),
    # a snapshot time that noise does not move (the peak lies on a snapshot here)
    "t_ge": (0.90, 1.0),
    # equal-mass particles: the total is exact, its interval has zero width
    "M_gas_total_t0": (1.0, 1.0),
}


@pytest.fixture(scope="module")
def ideal():
    series = (bc.ideal_series(seed, n_gas=20_000) for seed in range(N_SEEDS))
    return bc.coverage(series, n_resamples=100, seed=0)


def test_every_parameter_is_calibrated(ideal):
    assert ideal["n"] == N_SEEDS
    assert set(ideal["coverage"]) == set(BANDS)
    bad = {
        p: round(c, 3) for p, c in ideal["coverage"].items() if not BANDS[p][0] <= c <= BANDS[p][1]
    }
    assert not bad, f"coverage outside its band: {bad}"


def test_the_noise_parameters_are_not_merely_wide(ideal):
    """A calibrated interval has its planted value at |z| ~ 0.67 half-widths (median)."""
    for p in ("R_pl0", "M0", "R_pl_star", "sigma0", "eta_sigma"):
        z = np.abs(ideal["z"][p])
        assert 0.45 < np.median(z) < 1.0, p


#: the gas parameters judged on the rough series (the region's are judged apart: the
#: extraction finds the centre and region for itself, the planted ones are the true ones)
ROUGH_GAS = ("R_pl0", "M0", "t_ff", "SFE", "F_ret_max", "tau_col", "t_exp", "R_pl_ge")
N_ROUGH = 12


@pytest.fixture(scope="module")
def rough(tmp_path_factory):
    work = tmp_path_factory.mktemp("rough")
    series = [bc.rough_series(seed, workdir=work) for seed in range(N_ROUGH)]
    fixed = [dataclasses.replace(s, region=None) for s in series]  # the region held fixed
    return (
        bc.coverage(series, n_resamples=100, seed=0),
        bc.coverage(series, n_resamples=100, seed=0, overdispersed=False),
        bc.coverage(fixed, n_resamples=100, seed=0),
    )


@pytest.mark.slow
def test_rough_series_are_covered_because_the_clumpiness_is_counted(rough):
    """Rough series (fluctuating, drifting, a Gaussian cloud; written and extracted):
    their gas is several times clumpier than its 6000 particles, which resampling
    particles alone does not see (docs/method.md section 1.7.1).

    Measured on these 12 seeds: mean coverage of these parameters 0.79 with the
    clumpiness widening, 0.56 without it, 0.96 with its excess phi - 1 doubled and 0.88
    with the octant scatter of the gas inside each radius alone (the share's outside
    weight left out); on 60 seeds 0.77, 0.53 and 0.85 (docs/method.md section 1.7.5).
    12 seeds give a standard error of about 0.1 on each coverage.
    """
    widened, plain, _ = rough
    assert widened["n"] == N_ROUGH
    mean_w = np.mean([widened["coverage"][p] for p in ROUGH_GAS])
    mean_p = np.mean([plain["coverage"][p] for p in ROUGH_GAS])
    # about 68%: neither the unwidened intervals nor twice the clumpiness excess
    assert 0.65 <= mean_w <= 0.9, {p: widened["coverage"][p] for p in ROUGH_GAS}
    assert all(widened["coverage"][p] >= 0.5 for p in ROUGH_GAS), widened["coverage"]
    # without the widening the intervals are far too short
    assert mean_p <= 0.65 and mean_p < mean_w - 0.15, (mean_p, mean_w)
    # the planted value is neither always at the median (|z| ~ 0, too wide) nor beyond
    # the ends (|z| > 1)
    z = np.concatenate([np.abs(widened["z"][p]) for p in ("R_pl0", "M0")])
    assert 0.3 < np.median(z) < 1.0
    # the total of the written single-precision masses is not resampled: exact
    assert widened["coverage"]["M_gas_total_t0"] == 1.0


#: the region's parameters on the rough series
ROUGH_REGION = ("region_radius", "M_gas_region_t0", "SFE_region")


@pytest.mark.slow
def test_rough_region_is_covered_because_the_centre_is_redrawn(rough):
    """The region of a rough series is found from its stars about centres found on its
    clumpy, drifting gas; the planted region is about the true centre. Redrawing each
    snapshot's centre by its scatter (docs/method.md section 1.7.3) covers the region
    radius and the gas inside it; held fixed, the region's gas is covered far less.

    Measured on these 12 seeds: coverage 0.50 of region_radius, M_gas_region_t0 and
    SFE_region, median |z| of M_gas_region_t0 0.78; with the region held fixed 0.00,
    0.33, 0.33 and median |z| 1.91. On 60 seeds 0.63 each (held fixed: 0.37; docs/
    benchmarks.md). 12 seeds give a standard error of about 0.14 on a coverage; the
    median |z| separates the two far more clearly.
    """
    widened, _, fixed = rough
    cov = {p: widened["coverage"][p] for p in ROUGH_REGION}
    assert all(0.4 <= c <= 0.9 for c in cov.values()), cov
    assert cov["M_gas_region_t0"] == cov["SFE_region"]  # M_* is not resampled
    z = np.median(np.abs(widened["z"]["M_gas_region_t0"]))
    assert 0.4 < z < 1.3, z
    # held fixed: the planted region gas lies further out, and is covered less often
    z_fixed = np.median(np.abs(fixed["z"]["M_gas_region_t0"]))
    assert z_fixed > z + 0.5, (z_fixed, z)
    assert fixed["coverage"]["M_gas_region_t0"] < cov["M_gas_region_t0"]
    # a region radius held fixed has an interval of zero width: not the planted one
    assert fixed["coverage"]["region_radius"] == 0.0
