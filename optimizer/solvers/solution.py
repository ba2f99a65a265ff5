"""What a method's solve returns: one :class:`Solution` type for every method, and the
one rule that says whether a solver converged.

The status rule, in one line: a result is ``optimal`` when its solver's status is
in the accepted set (:func:`converged`), every limit holds on exact re-simulation
within the 0.1 % rule, and no verified candidate of the same run is better. This
module holds the first part, the accepted statuses:

* SLSQP (scipy): exit mode 0, "Optimization terminated successfully"; or exit
  mode 8, "Positive directional derivative for linesearch", at a point within
  its constraints when a restart of SLSQP from it finds no descent
  (:func:`no_descent`). Mode 8
  means the line search found no better point along a direction built from a
  BFGS estimate; at a constrained optimum, rounding alone can do that (measured:
  k2 36,078 N/m against the brute-force 36,070, excess 2e-11), so the point is
  re-checked rather than trusted or dropped;
* IPOPT: ``Solve_Succeeded`` or ``Solved_To_Acceptable_Level``.

The limits and the comparison with the other candidates are checked where the
exact re-simulation is (:func:`optimizer.optimization.driver.classify`,
:func:`optimizer.optimization.driver.optimize`).
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

#: SLSQP exit modes accepted as they are.
SLSQP_ACCEPTED = frozenset({0})
#: SLSQP exit modes accepted when a restart from the returned point finds no descent.
SLSQP_RECHECKED = frozenset({8})
#: IPOPT return statuses accepted.
IPOPT_ACCEPTED = frozenset({"Solve_Succeeded", "Solved_To_Acceptable_Level"})
#: A restart that improves the objective by less than this (relative) finds no descent.
NO_DESCENT = 1e-6
#: Largest constraint violation (scaled constraints, ``1 - value / limit``) of a point
#: within its constraints; a restart that lowers the violation by less than this finds
#: no descent towards feasibility.
FEASIBILITY = 1e-6
#: A constraint is active (its limit binds) when its value is within this fraction of
#: the limit, or beyond it: the 0.1 % rule of :func:`is_active`.
ACTIVE_RTOL = 1e-3


def is_active(value: float, limit: float) -> bool:
    """Whether a constraint of value ``value`` is active at ``limit``: within
    :data:`ACTIVE_RTOL` (0.1 %) below it, or above it. The one definition of the rule,
    used by the verification, the fronts' range search, the console and the reports."""
    return bool(value >= limit * (1 - ACTIVE_RTOL))


def descended(objective: float, violation: float, again_objective: float, again_violation: float) -> bool:
    """True when a restart from a point went further down: closer to feasibility by
    more than :data:`FEASIBILITY`, or as feasible and better by more than
    :data:`NO_DESCENT` of the objective.

    Parameters
    ----------
    objective, violation : float
        The point's objective (any unit; compared relatively) and its largest
        constraint violation (scaled, ``1 - value / limit``; >= 0).
    again_objective, again_violation : float
        The same of the restart's result.
    """
    if again_violation < violation - FEASIBILITY:
        return True
    as_feasible = again_violation <= max(violation, FEASIBILITY)
    return as_feasible and again_objective < objective - NO_DESCENT * max(abs(objective), 1e-300)


def no_descent(objective: float, violation: float, again_objective: float, again_violation: float) -> bool:
    """True when a point is accepted by its re-check: it is feasible (violation at most
    :data:`FEASIBILITY`) and a restart from it did not go further down (:func:`descended`).

    A point where SLSQP stops with its limits violated is never accepted, however the
    restart ends: it is a failure to find a feasible design, judged ``infeasible``.
    """
    return violation <= FEASIBILITY and not descended(objective, violation, again_objective,
                                                        again_violation)


def converged(solver: str, code: int | str | None, recheck: Callable[[], bool] | None = None) -> bool:
    """Whether a solve converged, from the solver's raw status (the status rule's first part).

    Parameters
    ----------
    solver : {"slsqp", "ipopt"}
        The solver.
    code : int or str
        SLSQP's exit mode (``OptimizeResult.status``) or IPOPT's ``return_status``.
    recheck : callable, optional
        For SLSQP's :data:`SLSQP_RECHECKED` modes: ``recheck() -> bool``, True when
        a restart from the returned point finds no descent (:func:`no_descent`).
        Without it those modes are not accepted.

    Returns
    -------
    bool
        True for an accepted status.
    """
    if solver == "slsqp":
        if code in SLSQP_ACCEPTED:
            return True
        return code in SLSQP_RECHECKED and recheck is not None and bool(recheck())
    if solver == "ipopt":
        return str(code) in IPOPT_ACCEPTED
    raise ValueError(f"unknown solver '{solver}'")


@dataclass
class Solution:
    """Raw result of one solve, before verification.

    Attributes
    ----------
    success : bool
        The solve converged by the status rule (:func:`converged`), judged from
        ``code``: not the solver's own flag.
    status : str
        The solver's own status text.
    values : dict
        Design parameters (SI).
    measures : dict
        Objective terms and constraints as the method evaluates them.
    objective : float
        The weighted objective (the method's value).
    iterations : int
        Solver iterations.
    wall_s : float
        Wall time of the solve (s).
    w, lam_x, lam_g : ndarray or None
        Primal point and multipliers of an NLP (collocation), for warm starts;
        None for methods without them.
    constraint_activity : dict
        Sum of |multipliers| per constraint, where the method has them.
    evaluations : int
        Designs simulated by the method itself (shooting), else 0.
    code : int or str or None
        The solver's raw status: SLSQP's exit mode, IPOPT's ``return_status``;
        None for a design that no solver returned (a ``--start`` design).
    """

    success: bool
    status: str
    values: dict[str, float]
    measures: dict[str, float]
    objective: float
    iterations: int
    wall_s: float
    w: np.ndarray | None = field(default=None, repr=False)
    lam_x: np.ndarray | None = field(default=None, repr=False)
    lam_g: np.ndarray | None = field(default=None, repr=False)
    constraint_activity: dict[str, float] = field(default_factory=dict)
    evaluations: int = 0
    code: int | str | None = None
