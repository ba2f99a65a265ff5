"""``qcar study``: not available yet."""
from __future__ import annotations

import argparse


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``qcar study``."""


def run(args: argparse.Namespace) -> int:
    """Not implemented yet: exits with status 1."""
    from ..errors import SolverFailure

    raise SolverFailure("qcar study is not implemented yet")
