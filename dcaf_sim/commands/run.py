"""``dcaf-sim run``: one realization from a CONFIG.toml or from an extraction's tables.

    dcaf-sim run CONFIG.toml -o RUN.h5
    dcaf-sim run --from-extract OUTDIR --gas tabulated|parameterized -o RUN.h5
                 [--seed N] [--t-end MYR] [--dt-output MYR] [--integrator ph4|petar]

An existing incomplete RUN.h5 made with the same config is resumed from its
last checkpoint; a complete one is left alone. The config keys are documented
in :mod:`dcaf_sim.config` and docs/config.md.
"""

import logging
import sys

__all__ = ["add_parser", "main"]


def add_parser(subparsers, name, help_text):
    """Register the subcommand."""
    p = subparsers.add_parser(name, help=help_text, description=help_text)
    p.add_argument("config", nargs="?", help="run config (TOML: [gas], [stars], [run])")
    p.add_argument("-o", "--output", required=True, help="output RUN.h5")
    p.add_argument(
        "--from-extract",
        metavar="OUTDIR",
        help="make the benchmark model of a `dcaf-extract run` output directory",
    )
    p.add_argument(
        "--gas",
        choices=("parameterized", "tabulated"),
        default="parameterized",
        help="background for --from-extract (default parameterized)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed for --from-extract (default 0)")
    p.add_argument("--t-end", type=float, default=25.0, help="Myr, for --from-extract (25)")
    p.add_argument(
        "--dt-output", type=float, default=0.25, help="Myr, power of two, for --from-extract"
    )
    p.add_argument("--integrator", choices=("ph4", "petar"), default="ph4")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(handler=main)
    return p


def main(args):
    """Validate the config (before starting anything), then run."""
    from dcaf_sim.config import config_from_extract, load_config
    from dcaf_sim.run import run_model

    if (args.config is None) == (args.from_extract is None):
        raise ValueError("give either CONFIG.toml or --from-extract OUTDIR (exactly one)")
    if args.config is not None:
        config = load_config(args.config)
    else:
        config = config_from_extract(
            args.from_extract,
            gas=args.gas,
            seed=args.seed,
            t_end=args.t_end,
            dt_output=args.dt_output,
            integrator=args.integrator,
        )
    logging.basicConfig(level=logging.INFO, format="dcaf-sim run: %(message)s")
    path = run_model(config, args.output, progress=not args.no_progress and sys.stderr.isatty())
    print(f"wrote {path}")
    return 0
