"""What the ``dcaf-extract`` and ``dcaf-sim`` command lines share.

Each subcommand lives in its own module (``<package>.commands.<name>``) with
``add_parser(subparsers, name, help_text)``, which sets ``handler=main`` on its
subparser. User errors (``ValueError``, ``OSError``) are printed as one line
``<prog> <command>: error: <message>`` with exit status 1; Ctrl-C exits 130.
"""

import argparse
import importlib
import logging
import os
import sys

from . import __version__

__all__ = ["build_parser", "configure_logging", "run_cli"]


def build_parser(prog, description, package, subcommands):
    """The argument parser of ``prog`` with every subcommand of ``package.commands``.

    Parameters
    ----------
    subcommands : dict
        subcommand name -> (module under ``package.commands``, one-line help).
    """
    parser = argparse.ArgumentParser(prog=prog, description=description)
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module, help_text) in subcommands.items():
        importlib.import_module(f"{package}.commands.{module}").add_parser(sub, name, help_text)
    return parser


def configure_logging(prog):
    """INFO messages of D-CAF on stderr; other libraries (AMUSE logs every worker
    state change at INFO, distributed its cluster's life) only from WARNING up."""
    # distributed sets its loggers' levels from dask's config when first imported
    os.environ.setdefault("DASK_LOGGING__DISTRIBUTED", "warning")
    logging.getLogger("distributed").setLevel(logging.WARNING)
    root = logging.getLogger()
    if not root.handlers:
        handler = logging.StreamHandler()
        handler.setFormatter(logging.Formatter(f"{prog}: %(message)s"))
        root.addHandler(handler)
    root.setLevel(logging.WARNING)
    for name in ("dcaf_extract", "dcaf_sim"):
        logging.getLogger(name).setLevel(logging.INFO)


def run_cli(parser, argv):
    """Parse ``argv`` and run the chosen subcommand; return the exit status."""
    args = parser.parse_args(argv)
    configure_logging(parser.prog)
    if args.command is None:
        parser.print_help()
        return 2
    try:
        return int(args.handler(args) or 0)
    except KeyboardInterrupt:
        print(f"{parser.prog}: interrupted; finished results are kept", file=sys.stderr)
        return 130
    except (ValueError, OSError) as exc:  # user-facing errors: one clear line
        print(f"{parser.prog} {args.command}: error: {exc}", file=sys.stderr)
        return 1
