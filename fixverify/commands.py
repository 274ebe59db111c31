"""Subcommands beyond `plan` (verify, run, scene, ...): registered on the CLI parser.

Kept apart from cli.py so the parser stays readable as commands grow.
"""

from __future__ import annotations


def register(sub, add_plan_options, plan_kwargs, progress, print_plan) -> None:
    """Add the remaining subcommands to ``sub`` (an argparse subparsers object)."""
    return None
