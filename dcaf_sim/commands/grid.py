"""``dcaf-sim grid``: expand a grid (preset or TOML file) and run it on Dask."""

import json
import sys

__all__ = ["add_parser", "main"]


def add_parser(subparsers, name, help_text):
    """Register the subcommand."""
    p = subparsers.add_parser(
        name,
        help=help_text,
        description=help_text
        + ". Each realization is one Dask task writing OUTDIR/runs/<model>/<NNN>.h5; "
        "finished realizations are never recomputed, so rerunning resumes a killed grid.",
    )
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("grid_file", nargs="?", metavar="GRID.toml", help="grid file")
    src.add_argument("--preset", help="built-in grid: paper-table2 (SPEC 2.4), paper-demo")
    p.add_argument("-o", "--outdir", help="output directory (required unless --dry-run)")
    p.add_argument("--dry-run", action="store_true", help="expand and print, run nothing")
    p.add_argument("--json", action="store_true", help="with --dry-run: print JSON")
    p.add_argument("--realizations", type=int, help="override realizations per model")
    backend = p.add_mutually_exclusive_group()
    backend.add_argument("--workers", type=int, help="LocalCluster processes (default: cores)")
    backend.add_argument("--scheduler", metavar="ADDRESS", help="a running Dask scheduler")
    backend.add_argument("--cluster", choices=["slurm", "pbs"], help="dask-jobqueue batch cluster")
    p.add_argument("--queue", help="batch queue / partition")
    p.add_argument("--cores", type=int, default=1, help="cores per batch job (default 1)")
    p.add_argument("--memory", default="2GB", help="memory per batch job (default 2GB)")
    p.add_argument("--jobs", type=int, default=1, help="batch jobs to start (default 1)")
    p.add_argument("--walltime", help="batch job walltime, e.g. 04:00:00")
    p.add_argument("--account", help="batch account / project")
    p.add_argument("--retries", type=int, default=1, help="extra attempts per failing task")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(handler=main)
    return p


def _load(args):
    import dataclasses

    from dcaf_sim import grid as gridmod

    g = gridmod.preset(args.preset) if args.preset else gridmod.load_grid(args.grid_file)
    if args.realizations is not None:
        if args.realizations < 1:
            raise ValueError(f"--realizations must be >= 1, got {args.realizations}")
        g = dataclasses.replace(
            g,
            models=tuple(dataclasses.replace(m, realizations=args.realizations) for m in g.models),
        )
    return g


def main(args):
    """Run the subcommand."""
    g = _load(args)
    if args.dry_run:
        d = g.to_dict()
        if args.cluster:
            from dcaf_sim import engine

            d["job_script"] = engine.job_script(
                args.cluster,
                queue=args.queue,
                cores=args.cores,
                memory=args.memory,
                walltime=args.walltime,
                account=args.account,
            )
        if args.json:
            json.dump(d, sys.stdout, indent=1)
            sys.stdout.write("\n")
        else:
            print(
                f"grid {g.name} ({g.source}): {len(g.models)} models, "
                f"{g.n_realizations} realizations"
            )
            for m in d["models"]:
                r_cl = m["R_cl"] if m["R_cl"] is not None else float("nan")
                print(
                    f"  {m['name']}: M_cl={m['M_cl']:.6g} Msun R_cl={r_cl:.4g}"
                    f" pc R_pl0={m['R_pl0']:.4g} pc M0={m['M0']:.6g} Msun t_ge={m['t_ge']:g}"
                    f" t_exp={m['t_exp']:g} Myr x{m['realizations']}"
                )
            if args.cluster:
                print(f"each {args.cluster} job runs:\n{d['job_script']}")
        return 0
    if not args.outdir:
        raise ValueError("-o/--outdir is required to run a grid (or use --dry-run)")
    if args.retries < 0:
        raise ValueError(f"--retries must be >= 0, got {args.retries}")
    from dcaf_sim import engine

    client, close = engine.start_cluster(
        workers=args.workers,
        scheduler=args.scheduler,
        cluster=args.cluster,
        queue=args.queue,
        cores=args.cores,
        memory=args.memory,
        jobs=args.jobs,
        walltime=args.walltime,
        account=args.account,
    )
    try:
        report = engine.run_grid(
            g, args.outdir, client=client, retries=args.retries, progress=not args.no_progress
        )
    finally:
        close()
    print(
        f"grid {g.name}: {len(report.results)}/{report.n_tasks} complete "
        f"({len(report.computed)} run now, {len(report.skipped)} already done), "
        f"{len(report.failed)} failed, {report.wall_s:.1f} s; tables in {args.outdir}"
    )
    for key, msg in report.failed.items():
        print(f"  failed {key}: {msg}", file=sys.stderr)
    return 0 if report.ok else 1
