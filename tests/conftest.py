"""Shared test helpers: the qcar command line run in this process or as its own process.

The tests mirror the package (``tests/models``, ``tests/optimizer/<layer>``, ``tests/commands``,
``tests/api``, ``tests/system``); the folders have no ``__init__.py``, so pytest puts each on
``sys.path`` and a test file's basename must be unique across all of them. Test files import
these helpers with ``from conftest import ...``.
"""
import functools
import subprocess
import sys

import pytest


def run_cli(capsys, *args):
    """``(exit status, stdout, stderr)`` of the qcar command line run in-process on ``args``: what
    this run printed (anything ``capsys`` held before is dropped)."""
    from qcar.optimizer.cli import main

    capsys.readouterr()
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


def qcar(*args, cwd=None, **kw):
    """``python -m qcar *args`` as its own process (the exit status is the process's own, start-up
    included): the ``subprocess.CompletedProcess``, stdout and stderr captured as text. ``kw``
    goes to :func:`subprocess.run` (``env``, ``timeout``...)."""
    return subprocess.run([sys.executable, "-m", "qcar", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, **kw)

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


def nonlinear_reference():
    """The independent reference of the nonlinear car (``tests/models/test_nonlinear.py``: LSODA at
    rtol 1e-11 on the first-order-hold road, the element laws written from the issue's equations
    apart from the model code), loaded as a module: ``reference(model, P, scenario)`` gives
    ``(signals after the lead-in, W)``; ``CURVE``, ``DUAL``, ``STOPS``, ``LIFT`` are its cases."""
    import importlib.util
    from pathlib import Path

    name = "nonlinear_reference_module"
    if name not in sys.modules:
        path = Path(__file__).parent / "models" / "test_nonlinear.py"
        spec = importlib.util.spec_from_file_location(name, path)
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        sys.modules[name] = mod
    return sys.modules[name]
