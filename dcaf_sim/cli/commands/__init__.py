"""Subcommands of ``dcaf-sim``, one module each."""
