"""``dcaf-sim run``: one realization from a CONFIG.toml or from an extraction's tables.

    dcaf-sim run CONFIG.toml -o RUN.h5 [--seed N] [--t-end MYR] [--dt-output MYR]
                 [--integrator NAME]
    dcaf-sim run --from-extract OUTDIR --gas tabulated|parameterized -o RUN.h5
                 [--seed N] [--t-end MYR] [--dt-output MYR] [--integrator NAME]

(the integrators and the laws of --gas are those of their registries:
:data:`dcaf_sim.integrators.INTEGRATORS`, :func:`dcaf_sim.gas.laws.laws_from_extraction`).

``--seed``, ``--t-end``, ``--dt-output`` and ``--integrator`` set the
``[run]`` keys of the same names, over the config's values; the config stored
in RUN.h5 is the one that ran. ``--gas`` chooses the background of
``--from-extract`` and is refused with a CONFIG.toml (whose ``[gas] law``
says it). An existing incomplete RUN.h5 made with the same config is resumed
from its last checkpoint; a complete one is left alone. The config keys are
documented in :mod:`dcaf_sim.config` and docs/config.md.
"""

from pathlib import Path

from dcaf_extract.cli.base import add_progress_argument, refuse
from dcaf_sim.gas.laws import laws_from_extraction
from dcaf_sim.integrators.base import DEFAULT_INTEGRATOR, INTEGRATORS

__all__ = ["RUN_OPTIONS", "add_parser", "main"]

#: CLI options that set a [run] key: option dest -> (key, default with --from-extract)
RUN_OPTIONS = {
    "seed": ("seed", 0),
    "t_end": ("t_end", 25.0),
    "dt_output": ("dt_output", 0.25),
    "integrator": ("integrator", DEFAULT_INTEGRATOR),
}


def add_parser(subparsers, name, help_text):
    """Register the subcommand."""
    p = subparsers.add_parser(
        name,
        help=help_text,
        description=help_text
        + ". --seed, --t-end, --dt-output and --integrator set the [run] keys of the same "
        "names over the config's; the config stored in the run file is the one that ran.",
    )
    p.add_argument("config", nargs="?", help="run config (TOML: [gas], [stars], [run])")
    p.add_argument("-o", "--output", required=True, help="output RUN.h5")
    p.add_argument(
        "--from-extract",
        metavar="OUTDIR",
        help="make the benchmark model of a `dcaf-extract run` output directory "
        "(default: none; give CONFIG.toml or this)",
    )
    p.add_argument(
        "--gas",
        choices=laws_from_extraction(),
        default=None,
        help="with --from-extract: the background (default: parameterized)",
    )
    p.add_argument(
        "--parameters",
        choices=("point", "bootstrap"),
        default=None,
        help="with --from-extract: the extraction's values ('point'), or those of one "
        "resample of its bootstrap.ecsv drawn from the seed ('bootstrap'; docs/method.md "
        "section 1.7) (default: point)",
    )
    p.add_argument(
        "--seed",
        type=int,
        default=None,
        help="[run] seed (default: the config's; 0 with --from-extract)",
    )
    p.add_argument(
        "--t-end",
        type=float,
        default=None,
        metavar="MYR",
        help="[run] t_end, Myr (default: the config's; 25 with --from-extract)",
    )
    p.add_argument(
        "--dt-output",
        type=float,
        default=None,
        metavar="MYR",
        help="[run] dt_output, Myr, a power of two (default: the config's, else 0.25)",
    )
    p.add_argument(
        "--integrator",
        choices=INTEGRATORS.names(),
        default=None,
        help=f"[run] integrator (default: the config's, else {DEFAULT_INTEGRATOR})",
    )
    add_progress_argument(p)
    p.set_defaults(handler=main)
    return p


def run_overrides(args):
    """The [run] keys the command line sets: dict key -> value (only the options given)."""
    return {
        key: getattr(args, dest)
        for dest, (key, _) in RUN_OPTIONS.items()
        if getattr(args, dest) is not None
    }


def main(args):
    """Validate the config (before starting anything), then run."""
    from dcaf_sim.config import config_from_extract, load_config
    from dcaf_sim.grid.engine import is_complete
    from dcaf_sim.run import run_model
    from dcaf_sim.run.plan import read_births_table

    if (args.config is None) == (args.from_extract is None):
        raise ValueError("give either CONFIG.toml or --from-extract OUTDIR (exactly one)")
    if Path(args.output).is_dir():
        raise ValueError(f"-o {args.output}: is a directory; give the run file (RUN.h5)")
    overrides = run_overrides(args)
    if args.config is not None:
        refuse(args, ["gas"], "applies to --from-extract only (a CONFIG.toml says [gas] law)")
        refuse(
            args,
            ["parameters"],
            "applies to --from-extract only (a CONFIG.toml says [gas] parameters)",
        )
        config = load_config(args.config, run=overrides)
        try:  # the tables it names are read now, before anything starts
            config.gas.background  # noqa: B018 (built once, kept for the run)
            if config.stars.births is not None:
                read_births_table(config.stars.births)
        except ValueError as exc:
            raise ValueError(f"config {args.config}: {exc}") from None
    else:
        values = {key: default for key, default in RUN_OPTIONS.values()}
        values.update(overrides)
        config = config_from_extract(
            args.from_extract,
            gas=args.gas or "parameterized",
            parameters=args.parameters or "point",
            **values,
        )
    done_before = is_complete(args.output)
    path = run_model(config, args.output, progress=not args.no_progress)
    if not done_before:
        print(f"wrote {path}")
    return 0
