"""Progress of a solve on stderr: the iteration, the objective and the infeasibility.

:func:`bar` gives a tqdm line that updates in place (``--quiet`` disables it)
and a ``report(iteration, objective, infeasibility)`` function; the
collocation solver calls it from IPOPT's iteration callback
(:func:`ipopt_callback`), the shooting reference from SLSQP's callback.
"""
from __future__ import annotations

from collections.abc import Callable

import numpy as np

Report = Callable[[int, float, float], None]


def on_terminal(quiet: bool = False) -> bool:
    """Whether progress is shown: not ``quiet`` and stderr is a terminal.

    A log file or a pipe gets no carriage-return updates, and a scripted run
    keeps a clean stderr. Every progress line and bar of qcar asks this.
    """
    import sys

    return not quiet and bool(getattr(sys.stderr, "isatty", lambda: False)())


def bar(desc: str, quiet: bool):
    """A tqdm line on stderr and its report function; returns ``(bar, report)``.

    Shown only when stderr is a terminal (a log file or a pipe gets no
    carriage-return updates, and a scripted run keeps a clean stderr) and
    ``quiet`` is false.

    The objective shown is the solver's own, relative to the nominal design's
    value (1 = nominal); the infeasibility is the largest violation of a
    scaled constraint (``value / limit - 1`` for the limits).
    """
    import sys

    if not on_terminal(quiet):  # nothing to draw: tqdm's import (20-80 ms) is not needed
        return _Silent(), lambda it, objective, infeasibility: None
    from tqdm import tqdm

    line = tqdm(desc=desc, unit="it", file=sys.stderr, disable=not on_terminal(quiet), dynamic_ncols=True,
                bar_format="{desc}: iteration {n}{postfix} [{elapsed}]")

    def report(it: int, objective: float, infeasibility: float) -> None:
        line.set_postfix_str(f"objective {objective:.6g}, infeasibility {infeasibility:.2e}",
                             refresh=False)
        line.update(it - line.n)

    return line, report


class _Silent:
    """The bar of a run that shows none (``close`` only)."""

    n = 0

    def close(self) -> None:
        """Nothing to close."""


def violation(g: np.ndarray, lbg: np.ndarray, ubg: np.ndarray) -> float:
    """Largest constraint violation ``max(lbg - g, g - ubg, 0)`` (the solver's scaled units)."""
    g = np.asarray(g, dtype=float).reshape(-1)
    with np.errstate(invalid="ignore"):
        worst = np.maximum(lbg - g, g - ubg)
    return float(max(np.nanmax(worst, initial=0.0), 0.0))


def ipopt_callback(nx: int, ng: int, lbg: np.ndarray, ubg: np.ndarray, report: Report | None):
    """A CasADi iteration callback for ``nlpsol(..., {"iteration_callback": cb})``.

    It receives the iterate ``(x, f, g, lam_x, lam_g, lam_p)`` after every
    IPOPT iteration and calls ``report(iteration, f, violation(g))`` (if
    given); it stops the solve only once a Ctrl-C is pending
    (:func:`optimizer.execution.process.deferred`), which the caller then raises.
    """
    import casadi as ca

    from .process import interrupted

    class _Callback(ca.Callback):
        def __init__(self) -> None:
            ca.Callback.__init__(self)
            self.iteration = -1  # IPOPT calls back at its iteration 0 (the start) too
            self.construct("qcar_progress", {})

        def get_n_in(self):  # noqa: D102
            return ca.nlpsol_n_out()

        def get_n_out(self):  # noqa: D102
            return 1

        def get_name_in(self, i):  # noqa: D102
            return ca.nlpsol_out(i)

        def get_name_out(self, i):  # noqa: D102
            return "ret"

        def get_sparsity_in(self, i):  # noqa: D102
            name = ca.nlpsol_out(i)
            if name == "f":
                return ca.Sparsity.scalar()
            if name in ("x", "lam_x"):
                return ca.Sparsity.dense(nx)
            if name in ("g", "lam_g"):
                return ca.Sparsity.dense(ng)
            return ca.Sparsity(0, 0)

        def eval(self, arg):  # noqa: D102
            self.iteration += 1  # IPOPT's own count, as optimum.json's solver.iterations
            if report is not None:
                report(self.iteration, float(arg[1]), violation(np.asarray(arg[2]), lbg, ubg))
            return [1 if interrupted() else 0]  # non-zero: IPOPT stops (User_Requested_Stop)

    return _Callback()
