"""``dcaf-sim cite``: the references of AMUSE and the N-body codes D-CAF uses."""

import sys

from ..amuse_env import citations, silence_citation_banner

__all__ = ["add_parser", "main"]


def add_parser(subparsers, name, help_text):
    """Register the subcommand."""
    p = subparsers.add_parser(name, help=help_text, description=help_text)
    p.set_defaults(handler=main)
    return p


def main(args):
    """Print the references, then keep AMUSE from printing them a second time at exit."""
    text = citations()
    silence_citation_banner()
    sys.stdout.write("Please cite AMUSE and the community codes you used:\n\n" + text + "\n")
    return 0
