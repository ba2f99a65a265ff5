"""Shared test helpers."""
import functools

import pytest


def run_cli(capsys, *args):
    """``(exit status, stdout, stderr)`` of the qcar command line run in-process on ``args``."""
    from qcar.optimizer.cli import main

    try:
        code = main([str(a) for a in args])
    except SystemExit as exc:  # argparse errors
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture
def cli(capsys):
    """``cli(*args) -> (exit status, stdout, stderr)`` of the qcar command line, in-process."""
    return functools.partial(run_cli, capsys)
