"""``dcaf-sim cite``: the D-CAF paper, and the references of AMUSE and its N-body codes."""

import sys

from dcaf_sim.amuse_env import citations, silence_citation_banner

__all__ = ["DCAF_PAPER", "add_parser", "main"]

#: The D-CAF paper as its manuscript gives it (no journal, year or identifier yet);
#: the README's "Citing D-CAF" section quotes it verbatim.
DCAF_PAPER = (
    "Farias, J. P., & Sills, A., Dynamical Cluster Assembly Framework (D-CAF): "
    "The Link Between Star Cluster Formation and Expansion Rates "
    "(manuscript; journal, year and identifier not yet assigned)"
)


def add_parser(subparsers, name, help_text):
    """Register the subcommand."""
    p = subparsers.add_parser(name, help=help_text, description=help_text)
    p.set_defaults(handler=main)
    return p


def main(args):
    """Print the references, then keep AMUSE from printing them a second time at exit."""
    from dcaf_sim.integrators import INTEGRATORS

    text = citations([INTEGRATORS[name].interface_module for name in INTEGRATORS])
    silence_citation_banner()
    sys.stdout.write(
        "Please cite the D-CAF paper:\n\n  "
        + DCAF_PAPER
        + "\n\nand AMUSE and the community codes you used:\n\n"
        + text
        + "\n"
    )
    return 0
