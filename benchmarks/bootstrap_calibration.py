"""Coverage of the bootstrap's 68% intervals over many seeded synthetic series, and the
stability of the interval ends against the number of resamples.

Coverage: for each seed, one synthetic series (:mod:`dcaf_extract.bootstrap.calibration`:
ideal ones in memory, rough ones written and extracted) is bootstrapped as
``dcaf-extract run --bootstrap N`` does; per parameter the script prints the fraction
of seeds whose interval [16th, 84th percentile] holds the planted value, its binomial
standard error, the median |z| = |planted - median| / half-width (0.67 for a calibrated
Gaussian interval), and the coverage without the clumpiness widening
(``overdispersed=False``).

Stability (``--stability``): one series bootstrapped with ``--stability`` different
seeds of the resampling at each ``--resamples`` value; per parameter the relative scatter
of the distances of the 16th and 84th percentiles from the median.

    .venv/bin/python benchmarks/bootstrap_calibration.py --seeds 200 --n-gas 20000
    .venv/bin/python benchmarks/bootstrap_calibration.py --generator rough --seeds 60 \
        --n-gas 6000 --n-snapshots 12
    .venv/bin/python benchmarks/bootstrap_calibration.py --generator rough --seeds 60 \
        --n-gas 6000 --n-snapshots 12 --field-cells 128   # a field that spans the cloud
    .venv/bin/python benchmarks/bootstrap_calibration.py --stability 20 --resamples 50 100 200
    .venv/bin/python benchmarks/bootstrap_calibration.py --centre-scatter --seeds 20 \
        --n-gas 6000 --n-snapshots 12

Centre scatter (``--centre-scatter``): rough series written and extracted; per snapshot,
the error of the centre the extraction found (``profiles.h5``) about the generator's
true centre, per axis, in units of the bootstrap's centre scatter s_i
(:func:`dcaf_extract.bootstrap.center_scatter`; docs/method.md section 1.7.3).
"""

import argparse
import functools
import time

import numpy as np

from dcaf_extract.bootstrap import calibration as bc
from dcaf_extract.synthetic.rough import Roughness


def _coverage(args):
    t = time.perf_counter()
    if args.generator == "ideal":
        make = bc.ideal_series
    else:
        roughness = None if args.field_cells is None else Roughness(field_cells=args.field_cells)
        make = functools.partial(bc.rough_series, roughness=roughness)
    series = [
        make(s, n_gas=args.n_gas, n_snapshots=args.n_snapshots)
        for s in range(args.first_seed, args.first_seed + args.seeds)
    ]
    t_made = time.perf_counter() - t
    res = bc.coverage(series, n_resamples=args.resamples[0], block=args.block)
    plain = bc.coverage(
        series, n_resamples=args.resamples[0], block=args.block, overdispersed=False
    )
    n = res["n"]
    block = "auto" if args.block is None else args.block
    print(
        f"{args.generator} generator: {n} seeds, {args.n_gas} gas particles, "
        f"{args.n_snapshots} snapshots, {args.resamples[0]} resamples, block {block} "
        f"({t_made:.0f} s to make the series, {time.perf_counter() - t - t_made:.0f} s "
        "to bootstrap them twice)"
    )
    print(f"{'parameter':18s} coverage  +-    median|z|   without the clumpiness widening")
    for p in res["parameters"]:
        c = res["coverage"][p]
        z = res["z"][p]
        z = z[np.isfinite(z)]
        med_z = f"{np.median(np.abs(z)):.2f}" if len(z) else "-"
        print(
            f"{p:18s} {c:6.2f}  {np.sqrt(c * (1 - c) / n):5.2f}  {med_z:>8s}   "
            f"{plain['coverage'][p]:6.2f}"
        )


def _stability(args):
    s = bc.ideal_series(args.first_seed, n_gas=args.n_gas, n_snapshots=args.n_snapshots)
    print(f"stability over {args.stability} resampling seeds (one series, {args.n_gas} gas)")
    rows, widths = {}, {}
    for n_b in args.resamples:
        lo_d, hi_d = {}, {}
        for seed in range(args.stability):
            boot = s.bootstrap(n_resamples=n_b, seed=seed, block=args.block)
            for p, (lo, med, hi) in boot.summary().items():
                lo_d.setdefault(p, []).append(med - lo)
                hi_d.setdefault(p, []).append(hi - med)
        for p in lo_d:
            a, b = np.array(lo_d[p]), np.array(hi_d[p])
            scale = abs(float(np.median(boot.draws[p]))) or 1.0
            if np.mean(a) > 1e-9 * scale and np.mean(b) > 1e-9 * scale:  # not an exact one
                rows.setdefault(p, []).append(
                    (np.std(a, ddof=1) / np.mean(a), np.std(b, ddof=1) / np.mean(b))
                )
                w = a + b
                widths.setdefault(p, []).append(np.std(w, ddof=1) / np.mean(w))
    print("relative scatter of (median - lo) / (hi - median), and of the width hi - lo:")
    print(f"{'parameter':18s} " + "  ".join(f"N={n:<4d} lo/hi  width" for n in args.resamples))
    for p, vals in rows.items():
        cells = [f"{a:5.1%}/{b:5.1%} {w:5.1%}" for (a, b), w in zip(vals, widths[p], strict=True)]
        print(f"{p:18s} " + "  ".join(cells))


def _centre_scatter(args):
    import shutil
    import tempfile
    from pathlib import Path

    import h5py

    from dcaf_extract.bootstrap import center_scatter, overdispersion
    from dcaf_extract.pipeline import run_extraction
    from dcaf_extract.snapshot.series import SnapshotSeries
    from dcaf_extract.synthetic import StarFormation, benchmark_gas, default_times, write_series

    gas = benchmark_gas()
    times = default_times(gas, args.n_snapshots)
    cells = 32 if args.field_cells is None else args.field_cells
    z = []
    for seed in range(args.first_seed, args.first_seed + args.seeds):
        tmp = Path(tempfile.mkdtemp(prefix="dcaf_centre_"))
        try:
            written = write_series(
                tmp / "snapshots", layout="starforge", gas=gas,
                stars=StarFormation(M_star=300.0), times_myr=times, seed=seed,
                n_gas=args.n_gas, realism="rough", roughness=Roughness(field_cells=cells),
            )  # fmt: skip
            res = run_extraction(SnapshotSeries.open(tmp / "snapshots"), tmp / "extract")
            with h5py.File(tmp / "extract" / "profiles.h5", "r") as f:
                snaps = f["snapshots"]
                found = np.array([snaps[k]["center"][()] for k in sorted(snaps)])
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
        bins = res.extra["bins"]
        sigma = center_scatter(bins, overdispersion(bins))
        z.append((found - written.centers) / sigma[:, None])
    z = np.array(z)  # (seed, snapshot, axis)
    print(
        f"centre error / s_i, per axis: {args.seeds} rough seeds, {args.n_gas} gas "
        f"particles, {args.n_snapshots} snapshots"
    )
    rms_all, rms_end = np.sqrt(np.mean(z**2)), np.sqrt(np.mean(z[:, -3:] ** 2))
    inside = np.mean(np.abs(z) < 1)
    print(
        f"rms over all snapshots {rms_all:.2f}, over the last three {rms_end:.2f}, "
        f"within one s_i {inside:.2f}"
    )
    print("rms by snapshot", " ".join(f"{v:.2f}" for v in np.sqrt(np.mean(z**2, axis=(0, 2)))))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=200)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--n-gas", type=int, default=20_000)
    ap.add_argument("--n-snapshots", type=int, default=16)
    ap.add_argument("--resamples", type=int, nargs="+", default=[100])
    ap.add_argument("--block", type=int, default=None)
    ap.add_argument("--stability", type=int, default=0, metavar="SEEDS")
    ap.add_argument("--generator", choices=("ideal", "rough"), default="ideal")
    ap.add_argument(
        "--field-cells",
        type=int,
        default=None,
        help="rough generator: cells per side of the fluctuation field's periodic grid "
        "(default that of dcaf_extract.bootstrap.calibration.rough_series)",
    )
    ap.add_argument(
        "--centre-scatter",
        action="store_true",
        help="the found centres' errors in units of the bootstrap's centre scatter",
    )
    args = ap.parse_args()
    if args.centre_scatter:
        _centre_scatter(args)
    elif args.stability:
        _stability(args)
    else:
        _coverage(args)


if __name__ == "__main__":
    main()
