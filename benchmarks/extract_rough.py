"""How well the extraction recovers every benchmark.ecsv parameter on rough synthetic series.

For each layout and seed: write the rough series of
``tests/extract/analysis/test_rough.py`` (same model, times and sizes unless
changed here), run ``dcaf-extract run`` on it (``--center``: auto, the default, and
optionally others), and compare every benchmark.ecsv column with the two planted sets
of :mod:`dcaf_extract.synthetic.planted` (``law``: what the generator was given; ``noiseless``:
the method on the generator's exact profile and birth records). Prints one markdown
table per layout and centre: law, noiseless, recovered (median over seeds) and the
largest |recovered / noiseless - 1| (or |recovered - noiseless| for t_ge, in Myr), and
writes the rows as JSON with ``--json``. Usage (docs/benchmarks.md)::

    .venv/bin/python benchmarks/extract_rough.py --layouts starforge torch --seeds 1 2 3 4 5 6
    .venv/bin/python benchmarks/extract_rough.py --layouts starforge --center auto domain \\
        --seeds 1 2 3
    .venv/bin/python benchmarks/extract_rough.py --profile uniform --seeds 1 2 3
"""

import argparse
import contextlib
import io
import json
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from dcaf_extract import tables
from dcaf_extract.cli import main as extract_main
from dcaf_extract.models.clouds import cloud_profile
from dcaf_extract.models.gasmodel import TwoPhaseGasModel
from dcaf_extract.synthetic import StarFormation, write_series
from dcaf_extract.synthetic.rough import Roughness

# the test series (tests/extract/analysis/test_rough.py)
T0, DT = 0.5, 0.25
GAS = TwoPhaseGasModel(M0=4000.0, R_pl0=1.5, t_ge=T0 + 2.0, F_ret_max=2.5, t_exp=1.2, t0=T0)
STARS = StarFormation(M_star=800.0, eta_r=0.5, eta_sigma=0.3, kappa_sigma=1.8)
N_SNAPSHOTS = 14
N_GAS = 20_000
CELLS_PER_SCALE = 2.0  # TORCH: half the writer's default resolution (test time)
ROUGH = Roughness()

PARAMETERS = (
    "R_pl0",
    "M0",
    "F_ret_max",
    "t_ge",
    "t_exp",
    "tau_col",
    "R_pl_ge",
    "t_ff",
    "M_star",
    "N_star",
    "SFE",
    "SFE_region",
    "R_pl_star",
    "sigma0",
    "kappa_sigma",
    "eta_r",
    "eta_sigma",
    "region_radius",
    "M_gas_region_t0",
    "M_gas_total_t0",
    "t0_sim",
)
#: compared as differences (Myr / exponent), not ratios
ABSOLUTE = {"t_ge", "kappa_sigma", "t0_sim"}


def one(layout, seed, center, workdir, *, n_gas, n_snapshots, roughness, torch_options):
    """(benchmark row, planted dict, seconds to write, seconds to extract)."""
    times = T0 + DT * np.arange(-1, n_snapshots - 1)
    snaps = workdir / f"{layout}-{seed}"
    t = time.perf_counter()
    if not snaps.exists():
        series = write_series(
            snaps, layout=layout, gas=GAS, stars=STARS, times_myr=times, seed=seed,
            n_gas=n_gas, realism="rough", roughness=roughness,
            torch_options=torch_options if layout == "torch" else None,
        )  # fmt: skip
        planted = series.planted
    else:
        planted = json.loads((snaps / "dcaf_synthetic.json").read_text())["planted"]
    t_write = time.perf_counter() - t
    out = workdir / f"{layout}-{seed}-{center}"
    t = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()):
        rc = extract_main(["run", str(snaps), "-o", str(out), "--quiet", "--center", center])
    if rc != 0:
        raise SystemExit(f"dcaf-extract run failed on {snaps}")
    t_extract = time.perf_counter() - t
    return tables.read_benchmark(out), planted, t_write, t_extract, scatter(out, roughness)


def scatter(out, roughness):
    """rms of measured / noiseless retention per shell fraction, snapshots after t0."""
    ret = tables.read_retention(out)
    profile = cloud_profile(roughness.get("profile", "gaussian"))
    t = np.asarray(ret["t"], dtype=float)
    r = np.asarray(ret["r"], dtype=float)
    sim = t + T0
    a = np.asarray(GAS.scale_radius(sim), dtype=float)
    exact = np.asarray(GAS.mass(sim)) * profile.enclosed_fraction(r, a)
    exact /= GAS.M0 * profile.enclosed_fraction(r, GAS.R_pl0)
    f = np.asarray(ret["f"], dtype=float)
    keep = t > 1e-9
    return {
        float(q): float(
            np.sqrt(np.mean((ret["F_ret"][keep & (f == q)] / exact[keep & (f == q)] - 1) ** 2))
        )
        for q in np.unique(f)
    }


def error(key, got, want):
    if want is None or not np.isfinite(want):
        return np.nan
    return abs(got - want) if key in ABSOLUTE else abs(got / want - 1.0)


def table(rows):
    """Markdown: law, noiseless (median), recovered (median), max error over seeds."""
    lines = [
        "| parameter | law (median) | noiseless (median) | recovered (median) | max error |",
        "|---|---|---|---|---|",
    ]
    for key in PARAMETERS:
        law = [r[1]["law"].get(key) for r in rows]
        clean = [r[1]["noiseless"].get(key) for r in rows]
        got = [float(r[0][key]) for r in rows]
        errs = [error(key, g, c) for g, c in zip(got, clean, strict=True)]
        unit = " Myr" if key in ("t_ge", "t0_sim") else ""
        e = np.nanmax(errs) if np.any(np.isfinite(errs)) else np.nan
        e_text = (
            "-"
            if not np.isfinite(e)
            else (f"{e:.3g}{unit}" if key in ABSOLUTE else f"{100 * e:.1f}%")
        )
        law_v = [v for v in law if v is not None]
        law_text = f"{np.median(law_v):.4g}" if law_v else "-"
        clean_median = np.median([c for c in clean if c is not None])
        lines.append(
            f"| {key} | {law_text} | {clean_median:.4g} | {np.median(got):.4g} | {e_text} |"
        )
    return "\n".join(lines)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--layouts", nargs="+", default=["starforge"], choices=("starforge", "torch"))
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--center", nargs="+", default=["auto"], choices=("auto", "domain"))
    ap.add_argument("--n-gas", type=int, default=N_GAS)
    ap.add_argument("--n-snapshots", type=int, default=N_SNAPSHOTS)
    ap.add_argument("--profile", default="gaussian", choices=("gaussian", "uniform", "plummer"))
    ap.add_argument("--sigma-lnrho", type=float, default=ROUGH.sigma_lnrho)
    ap.add_argument(
        "--cells-per-scale",
        type=float,
        default=CELLS_PER_SCALE,
        help=f"TORCH grid refinement (default {CELLS_PER_SCALE}, the tests')",
    )
    ap.add_argument("--json", default=None, help="also write the rows to this JSON file")
    args = ap.parse_args()
    work = Path(tempfile.mkdtemp(prefix="dcaf-rough-"))
    dump = {}
    try:
        for layout in args.layouts:
            for center in args.center:
                rows, scatters = [], []
                for seed in args.seeds:
                    b, planted, tw, te, sc = one(
                        layout, seed, center, work, n_gas=args.n_gas,
                        n_snapshots=args.n_snapshots,
                        roughness={"profile": args.profile, "sigma_lnrho": args.sigma_lnrho},
                        torch_options={"cells_per_scale": args.cells_per_scale},
                    )  # fmt: skip
                    rows.append((b, planted))
                    scatters.append(sc)
                    print(f"# {layout} seed {seed} center {center}: write {tw:.1f} s, "
                          f"extract {te:.1f} s", flush=True)  # fmt: skip
                print(f"\n{layout}, --center {center}, seeds {args.seeds}, profile "
                      f"{args.profile}, sigma_lnrho {args.sigma_lnrho}:\n")  # fmt: skip
                print(table(rows), flush=True)
                fr = sorted(scatters[0])
                rms = [100 * np.sqrt(np.mean([sc[q] ** 2 for sc in scatters])) for q in fr]
                print(
                    "\nrms of measured / noiseless retention after t0, per shell f: "
                    + ", ".join(f"f={q:g}: {v:.1f}%" for q, v in zip(fr, rms, strict=True))
                )
                dump[f"{layout}/{center}"] = [
                    {"seed": s, "recovered": {k: float(b[k]) for k in PARAMETERS}, "planted": p}
                    for s, (b, p) in zip(args.seeds, rows, strict=True)
                ]
    finally:
        shutil.rmtree(work, ignore_errors=True)
    if args.json:
        Path(args.json).write_text(json.dumps(dump, indent=1))


if __name__ == "__main__":
    main()
