"""The ``dcaf-sim`` command line.

Each subcommand lives in its own module under :mod:`dcaf_sim.commands`
and provides ``add_parser(subparsers)``; the module is imported only when
its subcommand runs, so ``--help`` stays fast.
"""

import argparse
import importlib
import logging
import os
import sys

from . import __version__
from .amuse_env import configure_amuse_environment, silence_citation_banner

__all__ = ["SUBCOMMANDS", "main"]

#: subcommand name -> (module under dcaf_sim.commands, one-line help)
SUBCOMMANDS = {
    "run": ("run", "run one realization from a CONFIG.toml or an extraction"),
    "show": ("show", "summarise a RUN.h5"),
    "analyze": ("analyze", "measure expansion, dispersions and bound fraction of a RUN.h5"),
    "grid": ("grid", "expand and run a grid of models on Dask"),
    "demo": ("demo", "run the whole pipeline on built-in synthetic data"),
    "cite": ("cite", "print the references of the codes used (AMUSE and its community codes)"),
}


def build_parser():
    """The argument parser with every subcommand."""
    parser = argparse.ArgumentParser(
        prog="dcaf-sim",
        description="D-CAF simulation: N-body runs of forming clusters in evolving gas.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module, help_text) in SUBCOMMANDS.items():
        _load(module).add_parser(sub, name, help_text)
    return parser


def _load(module):
    return importlib.import_module(f"dcaf_sim.commands.{module}")


def configure_logging():
    """INFO messages of D-CAF on stderr; other libraries (AMUSE logs every
    worker state change at INFO, distributed its cluster's life) only from WARNING up."""
    # distributed sets its loggers' levels from dask's config when first imported
    os.environ.setdefault("DASK_LOGGING__DISTRIBUTED", "warning")
    logging.getLogger("distributed").setLevel(logging.WARNING)
    root = logging.getLogger()
    if not root.handlers:
        handler = logging.StreamHandler()
        handler.setFormatter(logging.Formatter("dcaf-sim: %(message)s"))
        root.addHandler(handler)
    root.setLevel(logging.WARNING)
    for name in ("dcaf_extract", "dcaf_sim"):
        logging.getLogger(name).setLevel(logging.INFO)


def main(argv=None):
    """Entry point; returns the process exit code."""
    configure_amuse_environment()
    parser = build_parser()
    args = parser.parse_args(argv)
    configure_logging()
    if args.command is None:
        parser.print_help()
        return 2
    try:
        return int(args.handler(args) or 0)
    except KeyboardInterrupt:
        print("dcaf-sim: interrupted; finished results are kept", file=sys.stderr)
        return 130
    except (ValueError, OSError) as exc:  # user-facing errors: one clear line
        print(f"dcaf-sim {args.command}: error: {exc}", file=sys.stderr)
        return 1
    finally:
        if "amuse.support.literature" in sys.modules:  # `dcaf-sim cite` prints them
            silence_citation_banner()


if __name__ == "__main__":
    sys.exit(main())
