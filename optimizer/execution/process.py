"""Process life: Ctrl-C (SIGINT) as ``interrupted``, exit 130, and workers that die
with their parent.

The CLI calls :func:`install` first thing, before the heavy imports. From then
on a SIGINT sets a flag and raises :class:`KeyboardInterrupt`. Where Python
cannot raise it (a ``__del__``, a weakref or import-lock callback: Python would
print ``Exception ignored in ...``), it is deferred, silently: the flag stays
set, and the next safe point raises it (:func:`check_interrupt`: after every
solve, between a pool's tasks, before every commit). Native code that swallows
the exception (CasADi turns it into an IPOPT ``NonIpopt_Exception_Thrown``
status) cannot hide it either: the solve wrappers call :func:`check_interrupt`
afterwards, so an interrupted run is never recorded as a failure and commits
nothing; IPOPT's solves run inside :func:`deferred` (a flag only, and IPOPT
stops at its next iteration), because CasADi prints a warning for an exception
raised inside it. Once a run has committed its result (:func:`committed`), a SIGINT
changes nothing: the run has succeeded. Before :func:`arm` (while the CLI's own
imports run) a SIGINT prints ``interrupted`` and ends the process at once with
status 130.
"""
from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading

#: Exit status of an interrupted run (128 + SIGINT).
EXIT_INTERRUPTED = 130

_state = {"hit": False, "armed": False, "done": False, "defer": 0, "prog": "qcar"}
#: The ``sys.unraisablehook`` that :func:`install` found (what other exceptions go to).
_next_hook = [sys.__unraisablehook__]


def _handler(signum, frame) -> None:
    if _state["done"]:  # the result is in place: the run has succeeded, whatever comes now
        return
    _state["hit"] = True
    if _state["defer"]:  # native code runs: it stops at its next safe point (see deferred)
        return
    if not _state["armed"]:
        try:
            os.write(2, f"{_state['prog']}: interrupted\n".encode())
        finally:
            os._exit(EXIT_INTERRUPTED)
    raise KeyboardInterrupt


def _unraisable(info) -> None:
    """``sys.unraisablehook``: a Ctrl-C that landed where Python cannot raise it is
    deferred to the next :func:`check_interrupt` (its flag is set), not printed."""
    if isinstance(info.exc_value, KeyboardInterrupt) and (_state["hit"] or _state["done"]):
        return
    _next_hook[0](info)


def install(prog: str = "qcar") -> None:
    """Install the SIGINT handler and the hook that defers an interrupt Python cannot
    raise (main thread only; a no-op elsewhere)."""
    _state["prog"] = prog
    try:
        signal.signal(signal.SIGINT, _handler)
    except ValueError:  # not the main thread (an embedding application)
        return
    if sys.unraisablehook is not _unraisable:
        _next_hook[0] = sys.unraisablehook
        sys.unraisablehook = _unraisable


def arm(prog: str) -> None:
    """From now on a SIGINT raises :class:`KeyboardInterrupt` for the caller to handle."""
    _state["prog"] = prog
    _state["armed"] = True


def reset() -> None:
    """Forget an earlier SIGINT and commit (a new command starts; for in-process callers)."""
    _state["hit"] = False
    _state["done"] = False


def disarm() -> None:
    """Back to "print interrupted and exit 130 at once" (after the command ends)."""
    _state["armed"] = False


def committed() -> None:
    """The run's result is in place (:meth:`optimizer.outputs.output.OutputDir.commit`), or its
    exit status is decided: from now on a SIGINT is ignored and raises nothing."""
    _state["done"] = True


def program() -> str:
    """The name the interrupt message starts with (``qcar optimize``)."""
    return _state["prog"]


def interrupted() -> bool:
    """True once a SIGINT has arrived in this process."""
    return _state["hit"]


@contextlib.contextmanager
def deferred():
    """Hold a SIGINT as a flag while native code runs, and raise it at the end.

    CasADi calls Python's signal handlers from inside IPOPT and prints a warning
    (``KeyboardInterruptException``) when one raises there; inside this block the
    handler only sets the flag, IPOPT's iteration callback asks it to stop
    (:func:`optimizer.execution.progress.ipopt_callback`), and :func:`check_interrupt`
    raises on the way out. Only the main thread's blocks count: signal handlers
    run there.
    """
    main = threading.current_thread() is threading.main_thread()
    if main:
        _state["defer"] += 1
    try:
        yield
    finally:
        if main:
            _state["defer"] -= 1
    check_interrupt()


def check_interrupt() -> None:
    """Raise :class:`KeyboardInterrupt` if a SIGINT arrived (even one that native
    code caught and turned into an ordinary return, or that Python could not raise
    where it landed), unless the run has already committed its result."""
    if _state["hit"] and not _state["done"]:
        raise KeyboardInterrupt


def die_with_parent(parent_pid: int | None = None) -> None:
    """Make this (worker) process get SIGKILL when its parent dies (Linux
    ``prctl(PR_SET_PDEATHSIG)``); exit at once if the parent is already gone.
    Elsewhere a daemon thread polls the parent's pid instead."""
    parent_pid = parent_pid or os.getppid()
    if sys.platform.startswith("linux"):
        import ctypes

        try:
            libc = ctypes.CDLL(None, use_errno=True)
            pr_set_pdeathsig = 1
            if libc.prctl(pr_set_pdeathsig, signal.SIGKILL, 0, 0, 0) == 0:
                if os.getppid() != parent_pid:  # the parent died before prctl
                    os._exit(1)
                return
        except (OSError, AttributeError):
            pass
    import threading
    import time

    def watch() -> None:
        while True:
            if os.getppid() != parent_pid:
                os._exit(1)
            time.sleep(0.5)

    threading.Thread(target=watch, name="qcar-parent-watch", daemon=True).start()


def worker_init(parent_pid: int | None = None, ignore_sigint: bool = True) -> None:
    """Initializer of pool worker processes: die with the parent; leave Ctrl-C to the
    parent (which stops the pool) unless ``ignore_sigint`` is False."""
    die_with_parent(parent_pid)
    if ignore_sigint:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
