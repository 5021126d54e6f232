"""Extraction cost per added snapshot against a plain h5py + numpy script (docs/benchmarks.md).

For synthetic STARFORGE series (``dcaf_extract.synthetic.write_series``) of N gas
particles, times in one process (imports paid once), on this process's CPU time
(``time.process_time``: the other jobs of a shared machine inflate wall time, not this),
interleaved pass by pass:

1. ``bare``: a bare h5py read of the fields the extraction needs (PartType0
   Coordinates, Masses, Density, Potential; the PartType5 fields);
2. ``plain``: :func:`plain_work` on every snapshot: the same per-snapshot outputs as the
   extraction, written as the fastest straightforward h5py + numpy we know;
3. ``extract``: ``dcaf_extract.pipeline.run_extraction`` (fresh output directory, the
   region radius given, one worker), which also validates every value, fits each
   snapshot's Plummer with scipy, caches each snapshot's result and writes the tables.

Two series over the same time span, of n and 2n snapshots, give the cost per added
snapshot ((T_2n - T_n) / n), so start-up and the series-level fits cancel; each pass
times both series with every stage, and the medians and ranges over ``--passes`` are
reported with the ratios taken inside each pass. ``--max-memory 1GiB`` adds the
extraction under that memory bound (snapshots read in chunks: docs/method.md section
1.11); the other extraction stages read every snapshot whole. ``--engines yt`` adds the extraction
through yt's frontend; ``--default-region`` adds the extraction with the default region
(a stars-only pass first). ``--workers 1 2`` instead times whole runs (wall clock, default
region) of one series of ``--n-snapshots`` with each worker count, interleaved.

Usage::

    .venv/bin/python benchmarks/extract_baseline.py --n-gas 1000000 --n-snapshots 10 \
        --passes 3 [--engines h5py yt] [--default-region] [--data /tmp/series]
    .venv/bin/python benchmarks/extract_baseline.py --n-gas 1000000 --n-snapshots 50 \
        --workers 1 2 --passes 3 [--data /tmp/series]

``--data DIR`` keeps the written series there and reuses them on the next run.
"""

import argparse
import json
import os
import platform
import shutil
import tempfile
import time
from pathlib import Path

import h5py
import numpy as np
from plain_extraction import bare_read, bare_torch_read, plain_torch_work, plain_work

from dcaf_extract.analysis.shells import equal_volume_edges
from dcaf_extract.models.gasmodel import TwoPhaseGasModel
from dcaf_extract.pipeline import ExtractOptions, run_extraction
from dcaf_extract.snapshot.series import SnapshotSeries
from dcaf_extract.synthetic import StarFormation, write_series

GAS = TwoPhaseGasModel(M0=4000.0, R_pl0=1.5, t_ge=2.5, F_ret_max=2.5, t_exp=1.2, t0=0.5)
REGION = 6.0
N_SHELLS = 20

# ------------------------------------------------------------------ measurements


def _cpu(fn, *args, **kwargs):
    t = time.process_time()
    out = fn(*args, **kwargs)
    return time.process_time() - t, out


PLAIN = {"starforge": plain_work, "torch": plain_torch_work}
BARE = {"starforge": bare_read, "torch": bare_torch_read}


def plain_series(directory, ctx, *, lookup=False):
    """CPU seconds of the plain script over every snapshot of the series."""
    series = SnapshotSeries.open(directory)
    work = PLAIN[series.code]
    t = time.process_time()
    for p in series.paths:
        work(p, ctx, lookup=lookup)
    return time.process_time() - t


def bare_series(directory):
    series = SnapshotSeries.open(directory)
    read = BARE[series.code]
    t = time.process_time()
    for p in series.paths:
        read(p)
    return time.process_time() - t


def extract_series(
    directory, *, engine="h5py", region=REGION, workers=1, center="auto", max_memory=None
):
    """CPU seconds (this process) and wall seconds of one whole run_extraction (every
    snapshot read whole unless ``max_memory`` says otherwise)."""
    series = SnapshotSeries.open(directory, engine=engine)
    out = Path(tempfile.mkdtemp(prefix="dcaf-bench-out-"))
    try:
        opts = ExtractOptions(region_radius=region, center=center)
        w, c = time.perf_counter(), time.process_time()
        res = run_extraction(series, out, options=opts, workers=workers, max_memory=max_memory)
        return time.process_time() - c, time.perf_counter() - w, res
    finally:
        shutil.rmtree(out, ignore_errors=True)


def onset_context(directory, center="auto"):
    """The fixed radii and onset of the series, as the extraction finds them."""
    _, _, res = extract_series(directory, center=center)
    return {
        "center": center,
        "radii": np.asarray(res.extra["radii"], dtype=float),
        "r_cal": float(res.extra["r_cal"]),
        "edges": equal_volume_edges(REGION, N_SHELLS),
        "r_pl0": float(res.benchmark["R_pl0"]),
        "enclosed_t0": np.asarray(res.extra["enclosed_t0"], dtype=float),
    }


def check_same_outputs(directory, ctx):
    """The plain script's outputs against the extraction's, on one snapshot (rel. diff)."""
    from dcaf_extract.analysis.region import analysis_center
    from dcaf_extract.pipeline import analyse_gas, gas_fields_needed, star_records

    series = SnapshotSeries.open(directory)
    i = len(series) - 1
    snap = series.read(i, gas_fields=gas_fields_needed("auto", series.code))
    center = analysis_center(snap, ctx["center"])
    ref = analyse_gas(
        snap,
        center,
        radii=ctx["radii"],
        r_cal=ctx["r_cal"],
        edges=ctx["edges"],
        r_pl0=ctx["r_pl0"],
        enclosed_t0=ctx["enclosed_t0"],
    )
    ref["r_region"] = star_records(snap, center)["r_region"]
    got = PLAIN[series.code](series.paths[i], ctx)
    looked_up = PLAIN[series.code](series.paths[i], ctx, lookup=True)
    for key, value in got.items():
        if key != "stars" and not np.array_equal(value, looked_up[key], equal_nan=True):
            raise AssertionError(f"plain script: the lookup table changed {key}")
    worst = {}
    for key, value in got.items():
        if key in ref:
            a, b = np.asarray(value, dtype=float), np.asarray(ref[key], dtype=float)
            ok = np.isfinite(b) & (b != 0)
            worst[key] = float(np.max(np.abs(a[ok] / b[ok] - 1))) if ok.any() else 0.0
    return worst


#: TORCH series: the grid of benchmarks/extract_memory.py (a 2^3 root grid of 8^3-cell
#: blocks refined to level 6): ~1.7x10^6 leaf cells in ~3400 leaf blocks per snapshot
TORCH_GRID = {"max_level": 6, "base_blocks": 2, "cells_per_scale": 18.0}


def write(directory, n, n_gas, seed, code="starforge"):
    """A synthetic series of n snapshots over t = 0.3 .. 4.5 Myr (t0 = 0.5), reused if there."""
    directory = Path(directory)
    stamp = directory / "bench.json"
    want = {"n": n, "n_gas": n_gas, "seed": seed}
    if code == "torch":
        want = {"n": n, "code": code, "grid": TORCH_GRID, "seed": seed}
    if stamp.is_file() and json.loads(stamp.read_text()) == want:
        return directory
    shutil.rmtree(directory, ignore_errors=True)
    times = np.concatenate(([0.3], np.linspace(0.5, 4.5, n - 1)))
    layout = {"n_gas": n_gas} if code == "starforge" else {"torch_options": TORCH_GRID}
    write_series(
        directory,
        layout=code,
        gas=GAS,
        stars=StarFormation(M_star=500.0),
        times_myr=times,
        seed=seed,
        **layout,
    )
    stamp.write_text(json.dumps(want))
    return directory


def warm(directory, engines):
    """Read every file once per engine (page cache; yt's index files)."""
    for engine in engines:
        series = SnapshotSeries.open(directory, engine=engine)
        for i in range(len(series)):
            series[i]


def machine():
    cpu = "unknown CPU"
    with open("/proc/cpuinfo") as fh:
        for line in fh:
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    return (
        f"{platform.node()}, {os.cpu_count()} cores ({cpu}), python "
        f"{platform.python_version()}, numpy {np.__version__}, h5py {h5py.__version__}"
    )


def load():
    return " ".join(f"{x:.1f}" for x in os.getloadavg())


def _stats(values):
    v = np.asarray(values, dtype=float)
    return f"{np.median(v):.1f} ({v.min():.1f}-{v.max():.1f})"


def per_snapshot(args, base):
    n1, n2 = args.n_snapshots, 2 * args.n_snapshots
    size = args.n_gas if args.code == "starforge" else f"grid6-{args.cells_per_scale:g}"
    dirs = {
        n: write(base / f"{args.code}-{size}-{n}", n, args.n_gas, args.seed, args.code)
        for n in (n1, n2)
    }
    for d in dirs.values():
        warm(d, args.engines)
    ctx = onset_context(dirs[n2], args.center)
    worst = check_same_outputs(dirs[n2], ctx)
    print(f"machine: {machine()}")
    print(f"load at start: {load()}")
    print(
        "plain script against the extraction's analysis, last snapshot, largest relative "
        "difference: " + ", ".join(f"{k} {v:.1e}" for k, v in worst.items())
    )
    stages = ["bare", "plain", "plain_lookup"] + [f"extract_{e}" for e in args.engines]
    if args.default_region:
        stages.append("extract_h5py_default_region")
    if args.max_memory:
        stages.append("extract_h5py_chunked")
    per = {k: [] for k in stages}
    totals = {k: {n1: [], n2: []} for k in stages}
    for p in range(args.passes):
        t = {k: {} for k in stages}
        for n in (n1, n2):
            t["bare"][n] = bare_series(dirs[n])
            t["plain"][n] = plain_series(dirs[n], ctx)
            t["plain_lookup"][n] = plain_series(dirs[n], ctx, lookup=True)
            for e in args.engines:
                t[f"extract_{e}"][n] = extract_series(dirs[n], engine=e, center=args.center)[0]
            if args.default_region:
                t["extract_h5py_default_region"][n] = extract_series(
                    dirs[n], region=None, center=args.center
                )[0]
            if args.max_memory:
                t["extract_h5py_chunked"][n] = extract_series(
                    dirs[n], center=args.center, max_memory=args.max_memory
                )[0]
        for k in stages:
            totals[k][n1].append(t[k][n1])
            totals[k][n2].append(t[k][n2])
            per[k].append(1e3 * (t[k][n2] - t[k][n1]) / (n2 - n1))
        print(f"pass {p + 1}: load {load()}")
    what = f"N_gas = {args.n_gas}" if args.code == "starforge" else "TORCH grid " + str(TORCH_GRID)
    print(f"{what}; series of {n1} and {n2} snapshots; {args.passes} passes")
    print("CPU seconds (median, range over passes), and per added snapshot (ms):")
    print(
        f"| stage | total, n={n1} (s) | total, n={n2} (s) | per added snapshot (ms) "
        "| / plain | / plain_lookup |"
    )
    print("|---|---|---|---|---|---|")

    def ratio(k, ref):
        x = np.asarray(per[k]) / np.asarray(per[ref])
        return f"{np.median(x):.2f}x ({x.min():.2f}-{x.max():.2f})"

    for k in stages:
        print(
            f"| {k} | {np.median(totals[k][n1]):.2f} | {np.median(totals[k][n2]):.2f} "
            f"| {_stats(per[k])} | {ratio(k, 'plain')} | {ratio(k, 'plain_lookup')} |"
        )
    print(f"load at end: {load()}")


def _children_cpu():
    import resource

    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def workers_scaling(args, base):
    """Whole runs (default options) with each worker count, interleaved pass by pass."""
    n = args.n_snapshots
    d = write(base / f"starforge-{args.n_gas}-{n}", n, args.n_gas, args.seed)
    warm(d, ["h5py"])
    print(f"machine: {machine()}")
    print(f"{n} snapshots of {args.n_gas} gas particles, default options")
    wall = {w: [] for w in args.workers}
    cpu = {w: [] for w in args.workers}
    for p in range(args.passes):
        for w in args.workers:
            series = SnapshotSeries.open(d)
            out = Path(tempfile.mkdtemp(prefix="dcaf-bench-out-"))
            try:
                c, k, t = time.process_time(), _children_cpu(), time.perf_counter()
                run_extraction(series, out, options=ExtractOptions(), workers=w)
                wall[w].append(time.perf_counter() - t)
                cpu[w].append(time.process_time() - c + _children_cpu() - k)
            finally:
                shutil.rmtree(out, ignore_errors=True)
        times = ", ".join(f"{w}: {wall[w][-1]:.2f} s" for w in wall)
        print(f"pass {p + 1}: load {load()}: {times}")
    w1 = np.asarray(wall[args.workers[0]])
    print("| workers | whole run, wall (s) | CPU, all processes (s) | speed-up over the first |")
    print("|---|---|---|---|")
    for w, v in wall.items():
        ratio = w1 / np.asarray(v)
        print(
            f"| {w} | {_stats(v)} | {_stats(cpu[w])} | {np.median(ratio):.2f}x "
            f"({ratio.min():.2f}-{ratio.max():.2f}) |"
        )


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--code", choices=("starforge", "torch"), default="starforge")
    ap.add_argument("--n-gas", type=int, default=200_000, help="STARFORGE gas particles")
    ap.add_argument("--n-snapshots", type=int, default=10, help="the short series (n and 2n)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--passes", type=int, default=3, help="interleaved passes")
    ap.add_argument("--engines", nargs="+", default=["h5py"], choices=("yt", "h5py"))
    ap.add_argument(
        "--default-region",
        action="store_true",
        help="also time run_extraction with the default region (stars-only pass first)",
    )
    ap.add_argument(
        "--workers",
        type=int,
        nargs="+",
        default=None,
        help="instead: one series of --n-snapshots, whole runs with each worker count",
    )
    ap.add_argument("--data", type=Path, default=None, help="keep and reuse the series here")
    ap.add_argument(
        "--cells-per-scale",
        type=float,
        default=TORCH_GRID["cells_per_scale"],
        help="TORCH: the synthetic grid's resolution (leaf cells grow as its cube; "
        "default %(default)s: about 1.3x10^6 leaf cells)",
    )
    ap.add_argument(
        "--max-memory",
        default=None,
        help="also time run_extraction with this memory bound (e.g. 1GiB): snapshots whose "
        "whole read would need more are read in chunks (stage extract_h5py_chunked)",
    )
    ap.add_argument(
        "--center",
        choices=("auto", "domain"),
        default="auto",
        help="analysis centre of the extraction and the plain script (default auto: found "
        "in every snapshot by the shrinking sphere)",
    )
    args = ap.parse_args()
    TORCH_GRID["cells_per_scale"] = args.cells_per_scale
    base = args.data or Path(tempfile.mkdtemp(prefix="dcaf-bench-"))
    base.mkdir(parents=True, exist_ok=True)
    try:
        if args.workers:
            workers_scaling(args, base)
        else:
            per_snapshot(args, base)
    finally:
        if args.data is None:
            shutil.rmtree(base, ignore_errors=True)


if __name__ == "__main__":
    main()
