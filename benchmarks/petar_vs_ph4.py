"""PeTar against ph4 on the four corners of the paper grid: measurements and cost per realization.

Corners: SFE 0.05 and 0.5 times t_exp/t_ff 0.1 and 1.0 (Table 2's extremes of
the two axes the paper's figures run along), at t_ff 1 Myr, F_ret,max 2.5,
t_ge/t_ff 1, eta_sigma 0.3, eta_r 0.5, kappa_sigma 1.8, with a small stellar
mass (``--m-star``, default 100 Msun) and ``--seeds`` realizations each. Every
realization runs with both codes from the same seed (the same stars at the
same birth places), each in a fresh subprocess whose CPU is the process plus
its worker tree (benchmarks/sim_overhead.py), one at a time. PeTar runs with
its parameters from docs/method.md section 2.3.1 and one OpenMP thread.

Prints per corner and code the mean and standard deviation over the seeds of
R_h at t_ge and at the end, the bound fraction, dR_h/dt, the largest energy
error, the number of bound pairs at the end, and wall and CPU seconds per
realization, with the PeTar/ph4 ratio. ``--write-docs`` puts the table into
docs/benchmarks.md under its heading (only that subsection is replaced).

Usage::

    .venv/bin/python benchmarks/petar_vs_ph4.py [--m-star 100] [--seeds 4] [--t-end 8]
        [--write-docs]
"""

import argparse
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import sim_overhead

ROOT = Path(__file__).resolve().parents[1]
HEADING = "### PeTar against ph4 on the corners of the paper grid, M_* = {m_star:g} Msun"

GRID = """
name = "corners"
realizations = {seeds}
seed = {grid_seed}
[defaults]
M_star = {m_star}
t_ge_over_tff = 1.0
eta_sigma = 0.3
eta_r = 0.5
kappa_sigma = 1.8
F_ret_max = 2.5
t_ff = 1.0
t_end = {t_end}
[product]
SFE = [0.05, 0.5]
t_exp_over_tff = [0.1, 1.0]
"""

KEYS = ("R_h_ge_pc", "R_h_end_pc", "bound_fraction", "drdt_kms", "energy_error_max")
#: the quantities whose PeTar - ph4 difference is given in standard errors (Welch z)
Z_KEYS = ("R_h_ge_pc", "R_h_bound_pc", "R_h_end_pc", "bound_fraction", "drdt_kms")


def corner_tasks(m_star, seeds, t_end, grid_seed=2026):
    """The grid tasks of the four corners (dcaf_sim.grid), ``seeds`` realizations each."""
    from dcaf_sim import grid

    with tempfile.TemporaryDirectory() as tmp:
        f = Path(tmp) / "corners.toml"
        f.write_text(GRID.format(seeds=seeds, m_star=m_star, t_end=t_end, grid_seed=grid_seed))
        return grid.load_grid(f).tasks()


def measure(path):
    """The analysis values this comparison reports, from one run file."""
    from dcaf_sim.measure.analysis import analyze_run

    a = analyze_run(path)
    v = a.values
    out = {k: float(v.get(k, np.nan)) for k in KEYS}
    for key in ("bound_pairs", "hard_binaries"):
        out[key] = float(v.get(key, np.nan))
    times = np.asarray(a.series["times_myr"])
    i_b = int(np.argmin(np.abs(times - v["bound_time_myr"])))
    out["R_h_bound_pc"] = float(a.series["R_h_pc"][i_b])  # R_h at t_ge + 2 t_ff
    return out


def welch_z(petar, ph4):
    """(mean_PeTar - mean_ph4) / sqrt((s_PeTar^2 + s_ph4^2) / n), n realizations each."""
    p, h = np.asarray(petar, float), np.asarray(ph4, float)
    se = np.sqrt((p.var(ddof=1) + h.var(ddof=1)) / len(p))
    diff = p.mean() - h.mean()
    return float(diff / se) if se > 0 else (0.0 if diff == 0 else np.inf)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--m-star", type=float, default=100.0, help="stellar mass, Msun")
    p.add_argument("--seeds", type=int, default=4, help="realizations per corner")
    p.add_argument("--t-end", type=float, default=8.0, help="Myr")
    p.add_argument("--channel", default="sockets")
    p.add_argument("--write-docs", action="store_true")
    args = p.parse_args(argv)
    load = os.getloadavg()[0]
    tasks = corner_tasks(args.m_star, args.seeds, args.t_end)
    results = {}  # (model, code) -> list of dicts
    with tempfile.TemporaryDirectory() as tmp:
        for i, task in enumerate(tasks):
            for code in ("ph4", "petar"):
                cfg = {**task.config, "run": {**task.config["run"], "integrator": code}}
                name = f"t{i}-{code}"
                r = sim_overhead._measure(cfg, "dcaf", args.channel, tmp, name)
                m = measure(Path(tmp) / f"{name}-{args.channel}.h5")
                m.update(wall=r["wall"], cpu=r["user"] + r["sys"], n=r["n"])
                results.setdefault((task.model, code), []).append(m)
                print(
                    f"{task.key} {code}: wall {r['wall']:.1f} s, CPU {m['cpu']:.1f} s, "
                    f"N {r['n']}, bound {m['bound_fraction']:.3f}, "
                    f"dR/dt {m['drdt_kms']:.3f} km/s, dE {m['energy_error_max']:.1e}",
                    flush=True,
                )
    load_end = os.getloadavg()[0]
    lines = [
        f"Four corners of Table 2 (SFE 0.05 and 0.5, t_exp/t_ff 0.1 and 1.0; t_ff 1 Myr, "
        f"F_ret,max 2.5) with M_* = {args.m_star:g} Msun, {args.seeds} realizations each, "
        f"{args.t_end:g} Myr, {args.channel} channel, one realization at a time per "
        f"subprocess; both codes from the same seeds. Load average {load:.1f} at the start, "
        f"{load_end:.1f} at the end, on 2 cores (`nproc` = {os.cpu_count()}). Command: "
        f"`.venv/bin/python benchmarks/petar_vs_ph4.py --m-star {args.m_star:g} "
        f"--seeds {args.seeds} --t-end {args.t_end:g}`.",
        "",
        "| model | code | N | R_h(t_ge) (pc) | R_h(end) (pc) | bound fraction | dR_h/dt "
        "(km/s) | max energy error | bound pairs (hard) | wall (s) | CPU (s) | CPU PeTar/ph4 |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    zlines = [
        "",
        "PeTar - ph4 in standard errors (Welch z; R_h at t_ge, at t_ge + 2 t_ff, at the end, "
        "bound fraction, dR_h/dt):",
        "",
        "| model | " + " | ".join(Z_KEYS) + " |",
        "|---|" + "---|" * len(Z_KEYS),
    ]
    all_z = []

    def ms(values, fmt):
        a = np.asarray(values, float)
        return f"{np.nanmean(a):{fmt}} ± {np.nanstd(a, ddof=1):{fmt}}" if len(a) > 1 else "-"

    for model in dict.fromkeys(t.model for t in tasks):
        cpu_ph4 = np.mean([m["cpu"] for m in results[(model, "ph4")]])
        for code in ("ph4", "petar"):
            rows = results[(model, code)]
            col = {k: [m[k] for m in rows] for k in rows[0]}
            ratio = f"{np.mean(col['cpu']) / cpu_ph4:.2f}x" if code == "petar" else ""
            lines.append(
                f"| {model} | {code} | {np.mean(col['n']):.0f} | {ms(col['R_h_ge_pc'], '.3f')} "
                f"| {ms(col['R_h_end_pc'], '.2f')} | {ms(col['bound_fraction'], '.3f')} "
                f"| {ms(col['drdt_kms'], '.3f')} | {np.max(col['energy_error_max']):.1e} "
                f"| {ms(col['bound_pairs'], '.1f')} ({ms(col['hard_binaries'], '.1f')}) "
                f"| {np.mean(col['wall']):.1f} | {np.mean(col['cpu']):.1f} | {ratio} |"
            )
        z = [
            welch_z(
                [m[k] for m in results[(model, "petar")]],
                [m[k] for m in results[(model, "ph4")]],
            )
            for k in Z_KEYS
        ]
        all_z += z
        zlines.append(f"| {model} | " + " | ".join(f"{x:+.2f}" for x in z) + " |")
    if args.seeds > 1:
        zlines += [
            "",
            f"Over all {len(all_z)}: mean z^2 {np.mean(np.square(all_z)):.2f}, largest |z| "
            f"{np.max(np.abs(all_z)):.2f}.",
        ]
        lines += zlines
    text = "\n".join(lines)
    print(text)
    if args.write_docs:
        _write_docs(HEADING.format(m_star=args.m_star), text)


def _write_docs(heading, text):
    """Replace the subsection ``heading`` of docs/benchmarks.md (or append it)."""
    path = ROOT / "docs" / "benchmarks.md"
    doc = path.read_text()
    block = f"{heading}\n\n{text}\n"
    if heading in doc:
        start = doc.index(heading)
        ends = [e for e in (doc.find(f"\n{h} ", start + len(heading)) for h in ("###", "##"))]
        ends = [e for e in ends if e != -1]
        end = min(ends) + 1 if ends else len(doc)
        doc = doc[:start] + block + "\n" + doc[end:]
    else:
        doc = doc.rstrip("\n") + "\n\n" + block
    path.write_text(doc)


if __name__ == "__main__":
    main()
