"""Cost of one paper-grid realization per t_ff column and SFE row; projected core-hours.

Each realization runs in its own subprocess (dcaf_sim.run.run_model, ph4, sockets
channel); wall time and CPU time (user + sys of the process and of its AMUSE worker,
polled with psutil) are recorded. ``--jobs 2`` runs two side by side, as a grid on this
2-core machine would.

    .venv/bin/python benchmarks/grid_cost.py -o /tmp/grid_cost --jobs 2

The projection assumes the cost separates: cost(SFE, t_ff) = c_tff(t_ff) c_SFE(SFE) /
c_ref, with c_tff measured at the reference SFE and c_SFE at the reference t_ff; the
other parameters (F_ret,max, t_exp/t_ff) at their middle values.
"""

import argparse
import contextlib
import json
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import psutil

from dcaf_sim import grid

REF = {"SFE": 0.15, "F_ret_max": 2.5, "t_exp_over_tff": 0.5, "t_ff": 1.0}
TFF = [0.5, 1.0, 3.0, 10.0]
SFE = [0.05, 0.15, 0.3, 0.5]

CHILD = (
    "import json, sys\n"
    "from dcaf_sim import amuse_env\n"
    "from dcaf_sim.run import run_model\n"
    "run_model(json.loads(sys.argv[1]), sys.argv[2])\n"
    "amuse_env.silence_citation_banner()\n"
)


def run_one(task, outdir):
    path = Path(outdir) / task.output
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.exists():
        path.unlink()
    t0 = time.perf_counter()
    proc = subprocess.Popen(
        [sys.executable, "-c", CHILD, json.dumps(task.config), str(path)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    # CPU time of the run's Python process and of its AMUSE worker (a grandchild that
    # nobody waits for, so wait4/getrusage miss it): poll both, keep the last value seen
    root = psutil.Process(proc.pid)
    seen = {}
    while proc.poll() is None:
        with contextlib.suppress(psutil.Error):
            for p in [root, *root.children(recursive=True)]:
                with contextlib.suppress(psutil.Error):
                    t = p.cpu_times()
                    seen[(p.pid, p.create_time())] = (p.name(), t.user + t.system)
        time.sleep(0.2)
    wall = time.perf_counter() - t0
    err = proc.stderr.read().decode()[-500:]
    from dcaf_sim.measure.analysis import analyze_run

    a = analyze_run(path).values if proc.returncode == 0 else {}
    return {
        "model": task.model,
        "SFE": task.params["SFE"],
        "t_ff": task.params["t_ff"],
        "wall_s": wall,
        "cpu_s": sum(c for _, c in seen.values()),
        "cpu_by_process": sorted(f"{n}: {c:.1f}" for n, c in seen.values()),
        "returncode": proc.returncode,
        "stderr": err if proc.returncode else "",
        "energy_error_max": a.get("energy_error_max"),
        "drdt_kms": a.get("drdt_kms"),
        "bound_fraction": a.get("bound_fraction"),
        "N_final": a.get("N_final"),
    }


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("-o", "--outdir", required=True)
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--m-star", type=float, default=1000.0)
    p.add_argument("--t-end", type=float, default=25.0)
    args = p.parse_args(argv)
    combos = [{**REF, "t_ff": t} for t in TFF] + [
        {**REF, "SFE": s} for s in SFE if s != REF["SFE"]
    ]
    g = grid.grid_from_dict(
        {
            "name": "cost",
            "realizations": 1,
            "defaults": {
                "M_star": args.m_star,
                "t_ge_over_tff": 1.0,
                "eta_sigma": 0.3,
                "eta_r": 0.5,
                "kappa_sigma": 1.8,
                "t_end": args.t_end,
            },
            "models": combos,
        }
    )
    with ThreadPoolExecutor(args.jobs) as ex:
        rows = list(ex.map(lambda t: run_one(t, args.outdir), g.tasks()))
    Path(args.outdir).mkdir(parents=True, exist_ok=True)
    (Path(args.outdir) / "cost.json").write_text(json.dumps(rows, indent=1))
    print("| model | SFE | t_ff (Myr) | wall (s) | CPU (s) | max energy error |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['model']} | {r['SFE']:g} | {r['t_ff']:g} | {r['wall_s']:.0f} | "
            f"{r['cpu_s']:.0f} | {r['energy_error_max']} |"
        )
    by_tff = {r["t_ff"]: r["cpu_s"] for r in rows if r["SFE"] == REF["SFE"]}
    by_sfe = {r["SFE"]: r["cpu_s"] for r in rows if r["t_ff"] == REF["t_ff"]}
    ref = by_tff[REF["t_ff"]]
    per_combo = [by_tff[t] * by_sfe[s] / ref for t in TFF for s in SFE]
    total = sum(per_combo) * 3 * 3 * 10  # x F_ret,max x t_exp/t_ff x realizations
    print(
        f"\nprojected full grid (144 models x 10): {total / 3600:.1f} core-hours of CPU; "
        f"mean {sum(per_combo) / len(per_combo):.0f} s per realization"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
