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


def problem_of(**keys):
    """The resolved :class:`DesignProblem` of :class:`ProblemSpec` ``keys`` (None: the spec's
    default), by the path every front end takes: ``ProblemSpec(...).validate()``, then
    :func:`qcar.optimizer.problem.resolve`."""
    from qcar.optimizer.problem import resolve
    from qcar.optimizer.spec import ProblemSpec

    return resolve(ProblemSpec(**{k: v for k, v in keys.items() if v is not None}).validate())


def grid_study(extra: str = "", batch: int | None = None) -> str:
    """The TOML text of a small grid study over b2 (three cases of 1 s records), with
    ``extra`` appended (more ``[[vary]]`` tables) and an optional ``batch`` size."""
    head = 'name = "g"\nkind = "grid"\n' + (f"batch = {batch}\n" if batch is not None else "")
    return (head + '[scenario]\nduration_s = 1.0\nlead_in_s = 0.5\n'
            '[[vary]]\nname = "b2"\nvalues = [1000, 1550, 2100]\n' + extra)
