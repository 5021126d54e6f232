"""How far R_pl(t) holds beyond the test series (docs/benchmarks.md, "Accuracy").

Writes the synthetic series of ``tests/extract/analysis/test_synthetic_layouts.py``
(two-phase model M0 = 4000 Msun, R_pl0 = 1.5 pc, t_ge - t0 = 2 Myr, F_ret,max = 2.5,
t_exp = 1.2 Myr; 1500 Msun of stars; snapshots 0.2 Myr apart, seed 11), continued to
``--n-snapshots``, runs ``dcaf-extract run`` on it and prints R_pl / R_pl0 and the error
of the extracted R_pl(t) (%) per snapshot past ``--from-ratio`` R_pl0. Usage::

    .venv/bin/python benchmarks/extract_accuracy.py --n-gas 40000 400000 --n-snapshots 30
"""

import argparse
import shutil
import tempfile
from pathlib import Path

import numpy as np

from dcaf_extract import tables
from dcaf_extract.cli import main as extract_main
from dcaf_extract.models.gasmodel import TwoPhaseGasModel
from dcaf_extract.synthetic import StarFormation, write_series

T0, DT = 0.5, 0.2
GAS = TwoPhaseGasModel(M0=4000.0, R_pl0=1.5, t_ge=T0 + 2.0, F_ret_max=2.5, t_exp=1.2, t0=T0)
STARS = StarFormation(M_star=1500.0, eta_r=0.5, eta_sigma=0.3, kappa_sigma=1.8)


def errors(n_gas, n_snapshots, layout, seed, workdir):
    """(R_pl / R_pl0, relative error of the extracted R_pl) per snapshot from t0 on."""
    times = T0 + DT * np.arange(-1, n_snapshots - 1)
    snaps, out = workdir / f"{layout}-{n_gas}", workdir / f"{layout}-{n_gas}-out"
    write_series(
        snaps, layout=layout, gas=GAS, stars=STARS, times_myr=times, seed=seed, n_gas=n_gas
    )
    if extract_main(["run", str(snaps), "-o", str(out), "--quiet"]) != 0:
        raise SystemExit(f"dcaf-extract run failed on {snaps}")
    truth = GAS.scale_radius(times[1:])
    return truth / GAS.R_pl0, tables.read_gas_table(out)["R_pl"] / truth - 1.0


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n-gas", type=int, nargs="+", default=[40_000])
    ap.add_argument("--n-snapshots", type=int, default=30)
    ap.add_argument("--layout", choices=("starforge", "torch"), default="starforge")
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--from-ratio", type=float, default=3.0, help="print from R_pl / R_pl0")
    args = ap.parse_args()
    work = Path(tempfile.mkdtemp(prefix="dcaf-accuracy-"))
    try:
        rows = {n: errors(n, args.n_snapshots, args.layout, args.seed, work) for n in args.n_gas}
    finally:
        shutil.rmtree(work, ignore_errors=True)
    ratio = next(iter(rows.values()))[0]
    keep = ratio >= args.from_ratio
    print("| R_pl / R_pl0 | " + " | ".join(f"{x:.2f}" for x in ratio[keep]) + " |")
    print("|---|" + "---|" * int(keep.sum()))
    for n, (_, err) in rows.items():
        print(f"| {n} particles | " + " | ".join(f"{100 * e:.2f}" for e in err[keep]) + " |")
    for n, (_, err) in rows.items():
        off = np.flatnonzero(np.abs(err) > 0.02)
        where = f"R_pl = {ratio[off[0]]:.2f} R_pl0" if len(off) else "none"
        print(f"{n} particles: first snapshot off by more than 2%: {where}")


if __name__ == "__main__":
    main()
