"""The two special solves that find a sweep's range, on the sweep's collocation method.

* the *loose end*: the optimum with the trade-off constraint relaxed (ten times
  its nominal value, raised again while it is still active); its value of the
  trade-off measure is where the constraint stops being active;
* the *tight end*: the smallest value of the trade-off measure that the other
  limits and the bounds allow (:meth:`optimizer.solvers.methods.Collocation.minimise_limit`,
  the epigraph form of the same NLP).
"""
from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ..formulation.errors import SolverFailure
from ..solvers.methods import Collocation, Guess, Lyapunov, Method
from ..solvers.solution import Solution, is_active

#: The trade-off limit of the relaxed solve, as a multiple of its nominal value.
RELAX_FACTOR = 10.0


def loosest(method: Method, limits: Mapping[str, float], tradeoff: str,
            start: Guess | None = None) -> tuple[Solution, float]:
    """Optimum with the trade-off constraint relaxed, and the relaxed limit used.
    ``start``: the method's guess at the global phase's candidate (None: the nominal design).

    Raises
    ------
    SolverFailure
        If the relaxed optimisation does not converge.
    """
    nominal = max(method.problem.nominal[tradeoff], method.measure()[tradeoff])
    relax = RELAX_FACTOR * nominal
    for attempt in range(3):
        if attempt:
            relax *= RELAX_FACTOR  # still active: relax it further
        lim = dict(limits)
        lim[tradeoff] = relax
        sol = method.solve(lim, start)
        if not sol.success:
            raise SolverFailure(
                f"cannot find where the {tradeoff} limit stops being active: the optimisation "
                f"without it stopped with '{sol.status}'; check the other limits and --bounds, "
                "or give --range LO:HI")
        if not is_active(sol.measures[tradeoff], relax):
            break
    return sol, relax  # the relaxed limit of the last solve


def tightest(method: Collocation | Lyapunov, limits: Mapping[str, float],
             tradeoff: str) -> tuple[float, Guess, dict[str, Any]]:
    """Smallest feasible trade-off value, the design and the NLP's primal point there (a
    :class:`Guess`), and the solve's record."""
    return method.minimise_limit(limits, tradeoff)


def check_binds(tradeoff: str, lo_min: float, lo: float, hi: float) -> None:
    """Raise :class:`SolverFailure` unless the loose end ``hi`` lies above the first
    point's limit ``lo`` (``lo_min``: the smallest feasible value): else the trade-off
    constraint never binds, and there is no front."""
    if not hi > lo * (1 + 1e-6):
        raise SolverFailure(
            f"no trade-off: with the other limits, the smallest feasible {tradeoff} "
            f"({lo_min:.6g}) is already its value at the optimum ({hi:.6g}); the "
            f"{tradeoff} constraint never binds. Loosen the other limits or give --range LO:HI")
