"""The ``qcar`` command line: simulate, comfort, optimize, pareto, study, model.

Bad input is one line on stderr and exit status 2; an internal failure is
one line and exit status 1. No traceback is shown unless ``QCAR_DEBUG=1``.
Ctrl-C at any moment prints ``interrupted`` and exits 130 (see
:mod:`optimizer.execution.process`); a closed stdout (``qcar simulate | head``) ends the
run quietly with 141 (128 + SIGPIPE), as other command-line tools do.
"""
from __future__ import annotations

import os
import sys

from .execution import process

process.install()  # before any heavy import: Ctrl-C during them is "interrupted" too

import argparse  # noqa: E402
import importlib  # noqa: E402

#: Exit status when stdout is closed early (128 + SIGPIPE).
EXIT_BROKEN_PIPE = 141

COMMANDS = {
    "simulate": "simulate a design over a road; write timeseries.csv, metrics.json, plots",
    "comfort": "ISO 2631-1 metrics of a measured acceleration record (CSV)",
    "optimize": "tune b1, b2, k1, k2 for comfort under rattle-space and road-holding limits",
    "pareto": "trade-off front of comfort against one constraint (epsilon-constraint)",
    "study": "run a study file (TOML): variations, grids, samples, optimisations",
    "model": "a model's parameters (units, nominal values, bounds) and eigenfrequencies",
}


class Parser(argparse.ArgumentParser):
    """argparse with a one-line error and exit status 2."""

    def error(self, message: str) -> None:  # noqa: D102
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        sys.exit(2)

    def _get_values(self, action: argparse.Action, arg_strings: list[str]):  # noqa: D102
        # every value given on the command line passes here (the defaults do not): an
        # empty or blank one (--config '', --out=) is an error for every option alike
        if action.nargs not in (argparse.PARSER, argparse.REMAINDER):
            for text in arg_strings:
                if not text.strip():
                    name = "/".join(action.option_strings) or action.metavar or action.dest
                    self.error(f"argument {name}: expected a value, got an empty string")
        return super()._get_values(action, arg_strings)


def build_parser() -> Parser:
    """The full ``qcar`` parser; each command's options come from its module."""
    parser = Parser(prog="qcar", description="Quarter-car suspension ride-comfort design tool. "
                                             "All quantities are SI unless an option says otherwise.")
    from . import __version__

    parser.add_argument("--version", action="version", version=f"qcar {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    sub.required = True
    for name, help_text in COMMANDS.items():
        mod = importlib.import_module(f"qcar.optimizer.commands.{name}")
        p = sub.add_parser(name, help=help_text, description=getattr(mod, "DESCRIPTION", help_text))
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``qcar`` console script; returns the exit status.

    Called with ``argv`` (in-process, e.g. from tests) it restores the
    caller's SIGINT handler on return.
    """
    import signal
    import warnings

    # Process-wide settings are made here, at the entry, and nowhere else. CasADi's own
    # OpenBLAS (loaded with the IPOPT plugin at the first solve) serves MUMPS, whose fronts
    # on the banded KKT system are too small for BLAS threads: measured, its idle threads
    # spinning beside two solving processes cost qcar pareto 12 % of its wall time (35.7 s
    # against 31.8 s) and qcar optimize nothing. A user's own setting wins.
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    # NumPy's floating-point warnings are not messages for the user: every result
    # is checked for non-finite values, which are an error that names the metric
    warnings.filterwarnings("ignore", r".*(overflow|invalid value|divide by zero|underflow) "
                                      r"encountered", RuntimeWarning)
    previous, previous_hook = signal.getsignal(signal.SIGINT), sys.unraisablehook
    process.install()
    process.reset()
    prog = "qcar"
    process.arm(prog)
    try:
        try:
            if argv is None and sys.argv[1:2] in (["simulate"], ["optimize"]):
                # a process of its own: its figures are drawn by a worker, started now so that its
                # start-up (interpreter, matplotlib, fonts) overlaps the imports (--help: not started)
                from .outputs import figureworker

                figureworker.start()
            return _main(argv, prog)
        except KeyboardInterrupt:  # landed between _main's own handlers and here
            return _interrupted()
    finally:
        if "qcar.optimizer.outputs.figureworker" in sys.modules:  # one that no command took
            sys.modules["qcar.optimizer.outputs.figureworker"].shutdown()
        process.committed()  # the status is decided: a later SIGINT changes nothing
        process.disarm()
        if argv is None:
            # Python's shutdown puts SIG_DFL back in place of a Python handler, and a Ctrl-C
            # then killed runs that had succeeded; SIG_IGN it keeps until the process exits
            try:
                signal.signal(signal.SIGINT, signal.SIG_IGN)
            except ValueError:  # not the main thread
                pass
        elif previous is not None:
            sys.unraisablehook = previous_hook
            try:
                signal.signal(signal.SIGINT, previous)
            except ValueError:
                pass


def _interrupted() -> int:
    """Say ``interrupted`` once (a second Ctrl-C no longer raises) and return 130."""
    process.committed()
    sys.stderr.write(f"{process.program()}: interrupted\n")
    return process.EXIT_INTERRUPTED


def _main(argv: list[str] | None, prog: str) -> int:
    debug = os.environ.get("QCAR_DEBUG") == "1"
    try:
        args = build_parser().parse_args(argv)
        prog = f"qcar {args.command}"
        process.arm(prog)
        # after parsing: the error types come with the models (numpy), which --help does not need
        from .formulation.errors import INPUT_ERRORS, SolverFailure
    except KeyboardInterrupt:
        return _interrupted()
    except SystemExit as exc:  # argparse: --help and --version (0), a usage error (2, its line written)
        return exc.code if isinstance(exc.code, int) else 2
    try:
        return int(args._run(args) or 0)
    except KeyboardInterrupt:
        return _interrupted()
    except BrokenPipeError:
        return _broken_pipe()
    except INPUT_ERRORS as exc:
        if debug:
            raise
        sys.stderr.write(f"{prog}: error: {_one_line(exc)}\n")
        return 2
    except SolverFailure as exc:
        if process.interrupted():  # native code turned a Ctrl-C into a failed solve
            return _interrupted()
        if debug:
            raise
        sys.stderr.write(f"{prog}: {_one_line(exc)}\n")
        return 1
    except Exception as exc:  # an internal failure: still one clear line
        if process.interrupted():  # ... or one that a Ctrl-C caused inside native code
            return _interrupted()
        if debug:
            raise
        sys.stderr.write(f"{prog}: internal error: {type(exc).__name__}: "
                         f"{_one_line(exc)} (set QCAR_DEBUG=1 for a traceback)\n")
        return 1


def _broken_pipe() -> int:
    """The reader closed stdout: no message, and no second error when Python
    flushes stdout at exit."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass
    return EXIT_BROKEN_PIPE


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip() or type(exc).__name__
    return " ".join(text.split())


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
