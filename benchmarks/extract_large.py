"""A whole extraction of large snapshots under a memory bound against the whole reads
(docs/benchmarks.md, "From 10^6 to 5x10^7 particles"; docs/method.md section 1.11).

Writes (or reuses, ``--data``) a synthetic STARFORGE series of ``--n-snapshots``
snapshots of N gas particles (float32 fields, as STARFORGE writes them), then runs
``dcaf-extract run`` on it in a fresh process for each configuration, one worker, the
default region and centre: ``--max-memory`` each bound given, and ``--max-memory none``
(every snapshot read whole, as before chunks existed). For each it reports the peak
resident memory of the process (``ru_maxrss`` from ``wait4``) and that peak above the
same command's on a series of 2x10^4 particles (the interpreter and its imports, which
no bound covers; the smaller of two runs), its wall and CPU time,
and the largest difference of every float column of the tables from those of the
whole reads, relative to the column's largest value.

Usage::

    .venv/bin/python benchmarks/extract_large.py --n-gas 50000000 --n-snapshots 3 \
        --max-memory 4GiB 6GiB --data /tmp/large_5e7
"""

import argparse
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

TABLES = ("benchmark", "gas_table", "retention", "births", "stars_table")


def write(directory, n_gas, n_snapshots, seed):
    from dcaf_extract.models.gasmodel import TwoPhaseGasModel
    from dcaf_extract.synthetic import StarFormation, default_times, write_series

    if directory.is_dir() and any(directory.iterdir()):
        return
    gas = TwoPhaseGasModel(M0=4000.0, R_pl0=1.5, t_ge=2.5, F_ret_max=2.5, t_exp=1.2, t0=0.5)
    write_series(
        directory,
        layout="starforge",
        gas=gas,
        stars=StarFormation(M_star=500.0),
        times_myr=default_times(gas, n_snapshots),
        seed=seed,
        n_gas=n_gas,
        progress=True,
    )


def run(series, out, bound):
    """Peak RSS (bytes), wall and CPU seconds of one ``dcaf-extract run``."""
    exe = Path(sys.executable).with_name("dcaf-extract")
    cmd = [str(exe), "run", str(series), "-o", str(out), "--no-progress", "--max-memory", bound]
    t = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t
    err = proc.stderr.read()
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({proc.returncode}):\n{err}")
    return usage.ru_maxrss * 1024, wall, usage.ru_utime + usage.ru_stime


def largest_difference(a, b):
    from astropy.table import Table

    worst, where = 0.0, "-"
    for name in TABLES:
        ta, tb = Table.read(Path(a) / f"{name}.ecsv"), Table.read(Path(b) / f"{name}.ecsv")
        assert ta.colnames == tb.colnames, name
        for col in ta.colnames:
            x, y = np.asarray(ta[col]), np.asarray(tb[col])
            if x.dtype.kind != "f":
                assert np.array_equal(x, y), (name, col)
                continue
            ok = np.isfinite(x) & np.isfinite(y)
            assert np.array_equal(np.isfinite(x), np.isfinite(y)), (name, col)
            # relative to the column's largest value (a residual at rounding is 1e-13)
            scale = max(float(np.max(np.abs(x[ok]))), 1e-300) if ok.any() else 1.0
            d = float(np.max(np.abs(x[ok] - y[ok]) / scale)) if ok.any() else 0.0
            if d > worst:
                worst, where = d, f"{name}.{col}"
    return worst, where


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n-gas", type=int, default=50_000_000)
    ap.add_argument("--n-snapshots", type=int, default=3)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--max-memory", nargs="+", default=["4GiB"], help="bounds to run with")
    ap.add_argument("--data", type=Path, default=None, help="keep and reuse the series here")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="dcaf-large-") as tmp:
        series = args.data or Path(tmp) / "series"
        t = time.perf_counter()
        write(series, args.n_gas, args.n_snapshots, args.seed)
        print(f"series {series}: {args.n_snapshots} x {args.n_gas} particles "
              f"(written or found in {time.perf_counter() - t:.0f} s)")  # fmt: skip
        print(f"machine: {platform.machine()}, {os.cpu_count()} cores; load {os.getloadavg()}")
        field = sum(p.stat().st_size for p in Path(series).glob("*.hdf5")) / args.n_snapshots
        print(f"file bytes per snapshot: {field / 2**20:.0f} MiB")
        tiny = Path(tmp) / "tiny"
        write(tiny, 20_000, args.n_snapshots, args.seed)
        # the smaller of two runs (their peaks differ by up to 190 MiB between runs)
        base = min(run(tiny, Path(tmp) / f"tiny-out{k}", "none")[0] for k in range(2))
        print(f"peak RSS of the same run on 2x10^4 particles: {base / 2**20:.0f} MiB")
        print("| --max-memory | peak RSS (MiB) | above the small run's (MiB) | that / file bytes "
              "| wall (s) | CPU (s) | CPU ns per particle per snapshot "
              "| largest difference (column) |")  # fmt: skip
        print("|---|---|---|---|---|---|---|---|")
        whole = Path(tmp) / "whole"
        rows = {"none": run(series, whole, "none")}
        for bound in args.max_memory:
            rows[bound] = run(series, Path(tmp) / f"out-{bound}", bound)
        for bound, (peak, wall, cpu) in rows.items():
            if bound == "none":
                diff = "-"
            else:
                d, where = largest_difference(whole, Path(tmp) / f"out-{bound}")
                diff = f"{d:.1e} ({where})"
            per = 1e9 * cpu / (args.n_gas * args.n_snapshots)
            above = peak - base
            print(f"| {bound} | {peak / 2**20:.0f} | {above / 2**20:.0f} | {above / field:.2f} "
                  f"| {wall:.1f} | {cpu:.1f} | {per:.0f} | {diff} |")  # fmt: skip
        print(f"load at end {os.getloadavg()}")


if __name__ == "__main__":
    main()
