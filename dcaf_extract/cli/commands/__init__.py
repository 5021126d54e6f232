"""Subcommands of ``dcaf-extract``, one module each."""
