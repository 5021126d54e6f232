"""``dcaf-sim demo``: the main job on built-in synthetic data, end to end (dcaf_sim.cli.demo)."""

import json
import sys
from pathlib import Path

from dcaf_extract.cli.base import add_progress_argument

__all__ = ["add_parser", "main"]


def add_parser(subparsers, name, help_text):
    """Register the subcommand."""
    p = subparsers.add_parser(
        name,
        help=help_text,
        description="Write a synthetic STARFORGE series, extract it, run its tabulated and "
        "parameterised benchmark realizations and the reduced grid, analyse them and draw "
        "the paper's figures, all into one folder. Re-running resumes.",
    )
    p.add_argument(
        "-o",
        "--output",
        type=Path,
        default=Path("demo_output"),
        help="output folder (default: ./demo_output)",
    )
    p.add_argument("--workers", type=int, default=2, help="Dask workers (default: 2)")
    p.add_argument(
        "--seed",
        type=int,
        default=1,
        help="seed of the synthetic series and the runs (default: 1)",
    )
    add_progress_argument(p)
    p.set_defaults(handler=main)
    return p


def main(args):
    """Run the demo and print what it wrote."""
    from dcaf_sim.cli.demo import DemoSettings, run_demo

    if args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    summary = run_demo(
        args.output,
        DemoSettings(workers=args.workers, seed=args.seed),
        progress=not args.no_progress,
    )
    out = sys.stdout
    out.write("\nD-CAF demo finished. Recovered benchmark parameters (truth -> extracted):\n")
    truth, got = summary["truth"], summary["extracted"]
    for key in ("F_ret_max", "t_ge", "t_exp", "R_pl0", "M0", "eta_r", "eta_sigma", "kappa_sigma"):
        if key in got:
            t = truth.get(key)
            t_text = f"{t:.4g}" if isinstance(t, int | float) else "?"
            out.write(f"  {key:12s} {t_text:>10s} -> {got[key]:.4g}\n")
    for gas, values in summary["benchmark_analysis"].items():
        out.write(
            f"  benchmark run ({gas}): dR_h/dt = {values.get('drdt_kms', float('nan')):.3g} km/s,"
            f" bound fraction = {values.get('bound_fraction', float('nan')):.3g}\n"
        )
    out.write("\nWrote:\n")
    for step, files in summary["files"].items():
        if isinstance(files, dict):
            files = list(files.values())
        elif isinstance(files, str):
            files = [files]
        out.write(f"  {step}:\n" + "".join(f"    {f}\n" for f in files))
    out.write("Seconds per step: " + json.dumps(summary["seconds"]) + "\n")
    return 0
