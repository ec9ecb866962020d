"""The command line: the `slip-ros` dispatcher and one module per verb, the top layer."""

from .dispatch import SUBCOMMANDS, main

__all__ = ["main", "SUBCOMMANDS"]
