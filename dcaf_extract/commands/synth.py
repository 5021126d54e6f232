"""``dcaf-extract synth``: not yet implemented (see the issue tracker)."""


def add_parser(subparsers, name, help_text):
    """Register the subcommand."""
    p = subparsers.add_parser(name, help=help_text, description=help_text)
    p.set_defaults(handler=main)
    return p


def main(args):
    """Run the subcommand."""
    import sys

    print("dcaf-extract synth is not yet implemented", file=sys.stderr)
    return 2
