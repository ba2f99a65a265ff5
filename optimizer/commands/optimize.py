"""``qcar optimize``: not available yet."""
from __future__ import annotations

import argparse


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``qcar optimize``."""


def run(args: argparse.Namespace) -> int:
    """Not implemented yet: exits with status 1."""
    from ..errors import SolverFailure

    raise SolverFailure("qcar optimize is not implemented yet")
