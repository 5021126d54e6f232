"""Extraction cost per snapshot against two plain baselines (issue 4, docs/benchmarks.md).

For a synthetic STARFORGE series (``dcaf_extract.synthetic.write_series``) of N gas
particles, times, side by side in one process:

1. ``bare``: a bare h5py read of the fields the extraction needs (PartType0
   Coordinates, Masses, Density, Potential; PartType5 ParticleIDs, Coordinates,
   Velocities, BH_Mass/Masses, ProtoStellarAge);
2. ``plain``: the same read plus the per-snapshot work written as plain h5py + numpy
   (radii, enclosed masses inside fixed radii, equal-volume shells with their
   percentile statistics, star records): the fastest straightforward script;
3. ``extract``: ``dcaf_extract.pipeline.run_extraction`` on the same series (fresh
   cache, given region radius so every snapshot is read once), split into the reader
   (``series.read(i, gas_fields=...)``: the fields the extraction reads) and the
   analysis (``analyse_gas`` + ``star_records``).

Two series over the same time span (n and 2n snapshots) give the cost per added
snapshot, so start-up cancels. ``--engines yt h5py`` times the reader and the whole
extraction with each engine (``read_stars_*``: the stars-only read; ``extract_*``: the
whole run with the region given; with ``--default-region`` also the default region,
which adds the stars-only pass). ``--workers 1 2`` instead times the whole run (default
region) of one series of ``--n-snapshots`` with each worker count. Usage::

    .venv/bin/python benchmarks/extract_baseline.py --n-gas 200000 --n-snapshots 10 \
        --engines yt h5py [--default-region] [--memory] [--repeat 3] [--interleaved 3]
    .venv/bin/python benchmarks/extract_baseline.py --n-gas 20000 --n-snapshots 50 \
        --workers 1 2 --engines h5py
"""

import argparse
import os
import platform
import shutil
import tempfile
import time
from pathlib import Path

import h5py
import numpy as np

from dcaf_extract import plummer
from dcaf_extract.gasmodel import TwoPhaseGasModel
from dcaf_extract.pipeline import (
    ExtractOptions,
    analyse_gas,
    gas_fields_needed,
    run_extraction,
    star_records,
)
from dcaf_extract.retention import DEFAULT_FRACTIONS
from dcaf_extract.series import SnapshotSeries
from dcaf_extract.shells import equal_volume_edges
from dcaf_extract.synthetic import StarFormation, write_series

GAS = TwoPhaseGasModel(M0=4000.0, R_pl0=1.5, t_ge=2.5, F_ret_max=2.5, t_exp=1.2, t0=0.5)
REGION = 6.0


def bare_read(path):
    """Read the needed fields with h5py; return the arrays."""
    with h5py.File(path, "r") as f:
        g = f["PartType0"]
        out = {k: g[k][()] for k in ("Coordinates", "Masses", "Density", "Potential")}
        if "PartType5" in f:
            s = f["PartType5"]
            for k in ("ParticleIDs", "Coordinates", "Velocities", "ProtoStellarAge"):
                out["s_" + k] = s[k][()]
            out["s_mass"] = s["BH_Mass"][()] if "BH_Mass" in s else s["Masses"][()]
        out["box"] = f["Header"].attrs["BoxSize"]
    return out


def plain_work(path, radii, edges):
    """The per-snapshot work in plain numpy (code units = pc, Msun for the synthetic files).

    The fastest way we know, written straight: enclosed masses by each particle's place
    among the fixed radii (searchsorted + bincount, no sort of the particles), shells by
    an int16 shell index, one stable (radix) argsort of it, and a sort inside each shell
    for the percentiles.
    """
    d = bare_read(path)
    c = np.full(3, 0.5 * float(d["box"]))
    x = d["Coordinates"].astype(float) - c
    r = np.sqrt(np.einsum("ij,ij->i", x, x))
    del x
    m = d["Masses"].astype(float)
    place = np.searchsorted(radii, r, side="left")
    enclosed = np.cumsum(np.bincount(place, weights=m, minlength=len(radii) + 1))[:-1]
    n_sh = len(edges) - 1
    k = np.searchsorted(edges, r, side="right") - 1
    k[(k < 0) | (k >= n_sh)] = n_sh
    k = k.astype(np.int16)
    count = np.bincount(k, minlength=n_sh + 1)[:n_sh]
    shell_mass = np.bincount(k, weights=m, minlength=n_sh + 1)[:n_sh]
    order = np.argsort(k, kind="stable")
    bounds = np.concatenate(([0], np.cumsum(count)))
    q = np.array([0.0, 0.25, 0.5, 0.75, 1.0])
    stats = []
    for values in (d["Density"], d["Potential"]):
        v = values.astype(float)
        mean = np.bincount(k, weights=m * v, minlength=n_sh + 1)[:n_sh] / shell_mass
        p = np.full((len(q), n_sh), np.nan)
        for j in np.nonzero(count)[0]:
            block = np.sort(v[order[bounds[j] : bounds[j + 1]]])
            pos = q * (len(block) - 1)
            lo = np.floor(pos).astype(np.int64)
            hi = np.minimum(lo + 1, len(block) - 1)
            p[:, j] = block[lo] + (block[hi] - block[lo]) * (pos - lo)
        stats.append((mean, p))
    stars = None
    if "s_ParticleIDs" in d:
        stars = (d["s_ParticleIDs"], d["s_Coordinates"] - c, d["s_Velocities"], d["s_mass"])
    return enclosed, shell_mass, stats, stars


def analyse(snap, radii, edges, enclosed_t0):
    """The extraction's per-snapshot work on one read snapshot (gas, then star records)."""
    analyse_gas(
        snap,
        snap.center,
        radii=radii,
        r_cal=radii[1],
        edges=edges,
        r_pl0=GAS.R_pl0,
        enclosed_t0=enclosed_t0,
    )
    star_records(snap, snap.center)


def time_series(directory, radii, engines=("yt",), *, default_region=False):
    """Seconds spent in each stage over the whole series (one pass, warm files)."""
    edges = equal_volume_edges(REGION, 20)
    paths = SnapshotSeries.open(directory).paths
    t = {"bare": 0.0, "plain": 0.0}
    for p in paths:
        t0 = time.perf_counter()
        bare_read(p)
        t["bare"] += time.perf_counter() - t0
        t0 = time.perf_counter()
        plain_work(p, radii, edges)
        t["plain"] += time.perf_counter() - t0
    for engine in engines:
        series = SnapshotSeries.open(directory, engine=engine)
        t[f"read_{engine}"] = t[f"analysis_{engine}"] = t[f"read_stars_{engine}"] = 0.0
        for i in range(len(series)):
            t0 = time.perf_counter()
            series.read_stars(i)
            t1 = time.perf_counter()
            snap = series.read(i, gas_fields=gas_fields_needed("auto", series.code))
            t2 = time.perf_counter()
            analyse(snap, radii, edges, np.ones(len(radii)))
            t[f"read_stars_{engine}"] += t1 - t0
            t[f"read_{engine}"] += t2 - t1
            t[f"analysis_{engine}"] += time.perf_counter() - t2
        for label, opts in [("extract", ExtractOptions(region_radius=REGION))] + (
            [("extract_default_region", ExtractOptions())] if default_region else []
        ):
            out = Path(tempfile.mkdtemp(prefix="dcaf-bench-out-"))
            try:
                t0 = time.perf_counter()
                run_extraction(series, out, options=opts)
                t[f"{label}_{engine}"] = time.perf_counter() - t0
            finally:
                shutil.rmtree(out, ignore_errors=True)
    return t


def interleaved(directory, radii, engine, repeat):
    """Per snapshot, side by side: the plain script, the reader and the analysis (ms).

    Each snapshot is timed with the three one after the other, ``repeat`` times over
    the series; medians are robust to the machine's noise in a way that differences of
    totals are not.
    """
    edges = equal_volume_edges(REGION, 20)
    series = SnapshotSeries.open(directory, engine=engine)
    fields = gas_fields_needed("auto", series.code)
    enclosed_t0 = GAS.M0 * plummer.enclosed_fraction(radii, GAS.R_pl0)
    plain, read, analysis = [], [], []
    for _ in range(repeat):
        for i in range(series.t0_index, len(series)):
            t0 = time.perf_counter()
            plain_work(series.paths[i], radii, edges)
            t1 = time.perf_counter()
            snap = series.read(i, gas_fields=fields)
            t2 = time.perf_counter()
            analyse(snap, radii, edges, enclosed_t0)
            t3 = time.perf_counter()
            plain.append(t1 - t0)
            read.append(t2 - t1)
            analysis.append(t3 - t2)
    return {
        k: 1e3 * float(np.median(v))
        for k, v in (("plain", plain), ("read", read), ("analysis", analysis))
    }


def warm(directory, engines):
    """Read every file once per engine (page cache, yt's index files)."""
    for engine in engines:
        series = SnapshotSeries.open(directory, engine=engine)
        for i in range(len(series)):
            series[i]
    for p in SnapshotSeries.open(directory).paths:
        bare_read(p)


def workers_run(directory, workers, engine):
    """Whole run_extraction with the default region and ``workers`` workers (s)."""
    series = SnapshotSeries.open(directory, engine=engine)
    out = Path(tempfile.mkdtemp(prefix="dcaf-bench-out-"))
    try:
        t0 = time.perf_counter()
        run_extraction(series, out, options=ExtractOptions(), workers=workers)
        return time.perf_counter() - t0
    finally:
        shutil.rmtree(out, ignore_errors=True)


def _rss_bytes():
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    return 0


def _memory_child(directory, index, queue):
    series = SnapshotSeries.open(directory)
    path = series.paths[index]
    with h5py.File(path, "r") as f:
        names = ["PartType0/" + k for k in ("Coordinates", "Masses", "Density", "Potential")]
        names += [
            "PartType5/" + k
            for k in ("ParticleIDs", "Coordinates", "Velocities", "ProtoStellarAge", "BH_Mass")
        ]
        field_bytes = sum(f[k].nbytes for k in names if k in f)
    edges = equal_volume_edges(REGION, 20)
    radii = np.asarray([0.5, 0.8, 1.2, 1.9, 2.9, 4.2])
    base = _rss_bytes()
    snap = series[index]
    analyse(snap, radii, edges, np.ones(len(radii)))
    with open("/proc/self/status") as fh:  # VmHWM: ru_maxrss keeps the forking parent's peak
        peak = next(int(ln.split()[1]) * 1024 for ln in fh if ln.startswith("VmHWM:"))
    queue.put((field_bytes, peak - base, base))


def peak_memory(directory, index):
    """(bytes of the fields in the file, peak RSS growth of read + analysis) in a fresh process."""
    import multiprocessing as mp

    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    p = ctx.Process(target=_memory_child, args=(str(directory), index, q))
    p.start()
    out = q.get()
    p.join()
    return out


def _machine():
    cpu = "unknown CPU"
    with open("/proc/cpuinfo") as fh:
        for line in fh:
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    load = os.getloadavg()
    return (
        f"machine: {platform.node()}, {os.cpu_count()} cores ({cpu}), python "
        f"{platform.python_version()}; load average at the end {load[0]:.2f} {load[1]:.2f} "
        f"{load[2]:.2f}"
    )


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n-gas", type=int, default=200_000)
    ap.add_argument("--n-snapshots", type=int, default=10, help="the short series (n and 2n)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument(
        "--repeat", type=int, default=1, help="passes per series; each stage's minimum is kept"
    )
    ap.add_argument(
        "--interleaved",
        type=int,
        default=0,
        metavar="R",
        help="also time plain script, reader and analysis per snapshot side by side, R passes",
    )
    ap.add_argument("--engines", nargs="+", default=["yt"], choices=("yt", "h5py"))
    ap.add_argument(
        "--default-region",
        action="store_true",
        help="also time run_extraction with the default region (stars-only pass first)",
    )
    ap.add_argument("--memory", action="store_true", help="also peak memory of one snapshot")
    ap.add_argument(
        "--workers",
        type=int,
        nargs="+",
        default=None,
        help="instead: one series of --n-snapshots, whole run with each worker count",
    )
    args = ap.parse_args()
    radii = np.asarray([0.5, 0.8, 1.2, 1.9, 2.9, 4.2])
    base = Path(tempfile.mkdtemp(prefix="dcaf-bench-"))
    rows = {}
    try:
        if args.workers:
            n = args.n_snapshots
            d = base / f"n{n}"
            times = np.concatenate(([0.3], np.linspace(0.5, 4.5, n - 1)))
            write_series(
                d,
                layout="starforge",
                gas=GAS,
                stars=StarFormation(M_star=500.0),
                times_myr=times,
                seed=args.seed,
                n_gas=args.n_gas,
            )
            warm(d, args.engines)
            print(_machine())
            print(f"{n} snapshots of {args.n_gas} gas particles, default region")
            print("| engine | workers | whole run (s) |")
            print("|---|---|---|")
            for engine in args.engines:
                for w in args.workers:
                    print(f"| {engine} | {w} | {workers_run(d, w, engine):.2f} |")
            return
        for n in (args.n_snapshots, 2 * args.n_snapshots):
            times = np.concatenate(([0.3], np.linspace(0.5, 4.5, n - 1)))  # t0 = 0.5
            d = base / f"n{n}"
            write_series(
                d,
                layout="starforge",
                gas=GAS,
                stars=StarFormation(M_star=500.0),
                times_myr=times,
                seed=args.seed,
                n_gas=args.n_gas,
            )
            warm(d, args.engines)
            # the minimum over repeats of each stage's total: the least disturbed pass
            runs = [
                time_series(d, radii, args.engines, default_region=args.default_region)
                for _ in range(args.repeat)
            ]
            rows[n] = {k: min(r[k] for r in runs) for k in runs[0]}
            if args.interleaved and n == 2 * args.n_snapshots:
                inter = {e: interleaved(d, radii, e, args.interleaved) for e in args.engines}
            if args.memory and n == args.n_snapshots:
                mem = peak_memory(d, n - 1)
            shutil.rmtree(d, ignore_errors=True)
    finally:
        shutil.rmtree(base, ignore_errors=True)
    n1, n2 = sorted(rows)
    print(_machine())
    print(f"N_gas = {args.n_gas}, fractions {DEFAULT_FRACTIONS}")
    print(f"| stage | total, n={n1} (s) | total, n={n2} (s) | per added snapshot (ms) |")
    print("|---|---|---|---|")
    per = {}
    for key in rows[n1]:
        per[key] = 1e3 * (rows[n2][key] - rows[n1][key]) / (n2 - n1)
        print(f"| {key} | {rows[n1][key]:.3f} | {rows[n2][key]:.3f} | {per[key]:.1f} |")
    for engine in args.engines:
        print(
            f"{engine}: extract / plain per snapshot "
            f"{per['extract_' + engine] / per['plain']:.2f}x; "
            f"read / bare {per['read_' + engine] / per['bare']:.1f}x; analysis / plain "
            f"{per['analysis_' + engine] / per['plain']:.2f}x"
        )
    if args.interleaved:
        print(f"side by side per snapshot, medians over {args.interleaved} passes (ms):")
        print("| engine | plain script | reader | analysis | (reader + analysis) / plain |")
        print("|---|---|---|---|---|")
        for engine, t in inter.items():
            ratio = (t["read"] + t["analysis"]) / t["plain"]
            print(
                f"| {engine} | {t['plain']:.1f} | {t['read']:.1f} | {t['analysis']:.1f} "
                f"| {ratio:.2f}x |"
            )
    if args.memory:
        fb, grow, base = mem
        print(
            f"peak memory of one snapshot (read + analysis): {grow / 2**20:.1f} MiB above "
            f"{base / 2**20:.1f} MiB after imports; fields in the file {fb / 2**20:.1f} MiB "
            f"({grow / fb:.2f}x)"
        )


if __name__ == "__main__":
    main()
