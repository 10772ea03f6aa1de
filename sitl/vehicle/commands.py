"""`hil-landing` subcommands of the built-in vehicle (`sitl.vehicle`)."""

from __future__ import annotations

import argparse


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add this package's subcommands (each sets ``handler`` to a function of the namespace)."""
