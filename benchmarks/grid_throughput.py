"""Grid throughput with 1 and 2 Dask workers (LocalCluster, processes, 1 thread each).

The same realizations (fresh output directories) run once on 1 worker and once on
2; the wall time is that of run_grid (cluster start-up excluded).

    .venv/bin/python benchmarks/grid_throughput.py -o /tmp/grid_tp --realizations 4

Default load: the SFE 0.15 / F_ret,max 2.5 / t_exp = 0.5 t_ff / t_ff = 1 Myr model with
M_* = 300 Msun to 8 Myr (``--m-star``, ``--t-end``).
"""

import argparse
import dataclasses
import json
import shutil
import sys
from pathlib import Path

from dcaf_sim import grid
from dcaf_sim.grid import engine


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("-o", "--outdir", required=True)
    p.add_argument("--realizations", type=int, default=4)
    p.add_argument("--m-star", type=float, default=300.0)
    p.add_argument("--t-end", type=float, default=8.0)
    p.add_argument(
        "--synthetic",
        type=float,
        metavar="SECONDS",
        help="instead of ph4 runs, the engine's synthetic task burning SECONDS of CPU",
    )
    args = p.parse_args(argv)
    g = grid.grid_from_dict(
        {
            "name": "throughput",
            "realizations": args.realizations,
            "defaults": {
                "M_star": args.m_star,
                "t_ge_over_tff": 1.0,
                "eta_sigma": 0.3,
                "eta_r": 0.5,
                "kappa_sigma": 1.8,
                "t_end": args.t_end,
            },
            "models": [{"SFE": 0.15, "F_ret_max": 2.5, "t_exp_over_tff": 0.5, "t_ff": 1.0}],
        }
    )
    out = {}
    for workers in (1, 2):
        d = Path(args.outdir) / f"w{workers}"
        shutil.rmtree(d, ignore_errors=True)
        client, close = engine.start_cluster(workers=workers)
        try:
            if args.synthetic is not None:
                g = dataclasses.replace(g, config={"synthetic": {"seconds": args.synthetic}})
                rep = engine.run_grid(
                    g,
                    d,
                    client=client,
                    progress=False,
                    task_function=engine.synthetic_task,
                    analyze=engine.synthetic_analyze,
                )
            else:
                rep = engine.run_grid(g, d, client=client, progress=False)
        finally:
            close()
        if not rep.ok:
            raise SystemExit(f"{workers} worker(s): failures {rep.failed}")
        out[workers] = {
            "wall_s": rep.wall_s,
            "runs": len(rep.computed),
            "mean_task_s": sum(rep.task_wall_s.values()) / len(rep.task_wall_s),
        }
        print(
            f"{workers} worker(s): {rep.wall_s:.1f} s for {len(rep.computed)} realizations "
            f"({len(rep.computed) / rep.wall_s * 3600:.0f} per hour; mean task "
            f"{out[workers]['mean_task_s']:.1f} s)"
        )
    speedup = out[1]["wall_s"] / out[2]["wall_s"]
    print(f"speed-up 2 vs 1 worker: {speedup:.2f}x")
    (Path(args.outdir) / "throughput.json").write_text(json.dumps({**out, "speedup": speedup}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
