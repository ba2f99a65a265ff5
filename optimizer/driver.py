"""Optimisation driver: solve, re-simulate, verify, and decide the status.

Status rules (never optimistic):

* ``optimal``: the solver converged and the exact re-simulation meets every
  limit within ``tolerance`` (default 1 %);
* ``infeasible``: the solver proved or ended in local infeasibility; the
  constraints still violated at its last point are named;
* ``failed``: any other solver failure, or a converged design that violates
  a limit on re-simulation beyond the tolerance.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

from qcar.models.simulate import Simulation

from .collocation import Grid
from .methods import Method, make_method
from .objectives import measure_simulation
from .problem import MEASURES, DesignProblem
from .solution import Solution

TOLERANCE = 0.01
INFEASIBLE_STATUSES = ("Infeasible_Problem_Detected", "Restoration_Failed", "Local_Infeasibility")


@dataclass
class VerifiedResult:
    """A solution checked by the exact simulator, with the simulation it ran.

    Attributes
    ----------
    problem : DesignProblem
        The problem, with the limits the solution was held to.
    solution : Solution
        What the method returned.
    status, message : str
        ``optimal``, ``infeasible`` or ``failed`` and why (:func:`classify`).
    resim : dict
        Every objective and constraint measure of the design, re-simulated.
    solver_values : dict
        The same measures as the method saw them, where it has them.
    objective_resim : float
        The (weighted) objective, re-simulated.
    active : dict
        Per constraint, whether it binds (within 0.1 %).
    simulation : Simulation
        The design's exact simulation, every output signal: the files are
        written from it, nothing simulates the design again.
    tolerance : float
        The relative excess over a limit that was accepted.
    """

    problem: DesignProblem
    solution: Solution
    status: str
    message: str
    resim: dict[str, float]             # objective terms and constraints, exact simulator
    solver_values: dict[str, float]     # the same as the method saw them
    objective_resim: float
    active: dict[str, bool]
    simulation: Simulation = field(repr=False)
    tolerance: float = TOLERANCE

    @property
    def ok(self) -> bool:
        """True only for status ``optimal``."""
        return self.status == "optimal"

    @property
    def values(self) -> dict[str, float]:
        """The design parameters (SI)."""
        return dict(self.solution.values)

    @property
    def objective_solver(self) -> float:
        """The objective as the method saw it."""
        return float(self.solution.objective)

    @property
    def iterations(self) -> int:
        """Solver iterations."""
        return int(self.solution.iterations)

    @property
    def solver_status(self) -> str:
        """The solver's own status text."""
        return self.solution.status


@dataclass
class OptimizationResult(VerifiedResult):
    """A verified result and what ``optimum.json`` records of the method that found it."""

    method: str = ""
    wall_s: float = 0.0
    build_s: float = 0.0
    nlp_variables: int = 0
    extra: dict[str, Any] = field(default_factory=dict)


def objective_value(problem: DesignProblem, vals: dict[str, float]) -> float:
    """The problem's (weighted) objective from measure values ``vals``."""
    return problem.objective_value(vals)


def feasible_limits(problem: DesignProblem, method: Method) -> dict[str, float]:
    """The limits ``method`` holds ``problem`` to (see :meth:`optimizer.methods.Method.limits`)."""
    return method.limits()


def classify(converged: bool, solver_status: str, resim: dict[str, float],
             limits: dict[str, float], tolerance: float = TOLERANCE) -> tuple[str, str]:
    """Status and message of a solve from its re-simulated constraint values.

    ``optimal`` only when the solver converged and every limit holds on exact
    re-simulation within ``tolerance`` (relative); ``infeasible`` when the
    solver reports infeasibility or stopped with a limit violated; ``failed``
    otherwise. Never optimistic.
    """
    excess = {c: resim[c] / lim - 1.0 for c, lim in limits.items()}
    violated = [c for c, e in excess.items() if e > tolerance]
    if converged and not violated:
        return "optimal", "converged; the re-simulated design meets every limit"
    if converged:
        return "failed", ("the collocation optimum violates " + ", ".join(
            f"{c} by {100 * excess[c]:.2f}%" for c in violated) +
            " on exact re-simulation; refine the grid (--grid-rate) or tighten that limit")
    if any(s in solver_status for s in INFEASIBLE_STATUSES) or violated:
        names = violated or [c for c, e in excess.items() if e > 0] or list(limits)
        return "infeasible", ("no design within the bounds meets the limits on " + ", ".join(names) +
                              f" (solver: {solver_status}); loosen those limits or widen --bounds")
    return "failed", (f"the solver stopped with '{solver_status}'; try wider --bounds, looser "
                      "--limit values or another --grid-rate")


def verify(problem: DesignProblem, solution: Solution, tolerance: float = TOLERANCE,
           compare_nominal: bool = True) -> VerifiedResult:
    """Re-simulate ``solution``'s design once with the exact stepper and decide its status.

    Parameters
    ----------
    problem : DesignProblem
        The problem with the limits the solution was held to.
    solution : Solution
        A method's result.
    tolerance : float
        Relative excess over a limit accepted on re-simulation.
    compare_nominal : bool
        A converged design worse than a feasible nominal design is ``failed``
        (``qcar optimize``); a sweep point that costs comfort by design is not.
    """
    sim = problem.simulate(solution.values)
    resim = measure_simulation(sim, MEASURES)
    obj_resim = problem.objective_value(resim)
    solver_vals = {n: solution.measures[n] for n in problem.measures if n in solution.measures}
    active = {c: bool(solver_vals.get(c, resim[c]) >= lim * (1 - 1e-3)) for c, lim in problem.limits.items()}
    status, msg = classify(solution.success, solution.status, resim, problem.limits, tolerance)
    if compare_nominal:
        nominal_ok = all(problem.nominal[c] <= lim * (1 + tolerance) for c, lim in problem.limits.items())
        worse = obj_resim > problem.objective_value(problem.nominal) * (1 + 1e-9)
        if status == "optimal" and nominal_ok and worse:
            # a converged local optimum worse than a feasible start is not a success
            status, msg = "failed", "the solver converged to a design worse than nominal"
        elif status == "optimal" and not nominal_ok:
            # limits tighter than the nominal design's own values: the optimum may cost comfort
            msg += " (the nominal design does not meet these limits, so the optimum may be worse than it)"
    return VerifiedResult(problem=problem, solution=solution, status=status, message=msg, resim=resim,
                          solver_values=solver_vals, objective_resim=obj_resim, active=active,
                          simulation=sim, tolerance=tolerance)


def optimize(problem: DesignProblem, method: str = "collocation", grid: Grid | None = None,
             tolerance: float = TOLERANCE) -> OptimizationResult:
    """Solve ``problem`` and verify the optimum with the exact simulator.

    Parameters
    ----------
    problem : DesignProblem
        The resolved problem (see :func:`optimizer.problem.resolve`); it is not changed.
    method : {"collocation", "shooting"}
        Direct collocation with IPOPT, or SLSQP over the exact simulator.
    grid : Grid, optional
        Collocation grid (intervals per second, degree).
    tolerance : float
        Relative excess over a limit accepted on re-simulation.
    """
    t0 = time.perf_counter()
    m = make_method(method, problem, grid)
    problem = problem.with_limits(m.limits())  # a new problem: the caller's is unchanged
    sol = m.solve(problem.limits)
    res = verify(problem, sol, tolerance)
    extra = dict(m.record())
    extra.pop("ipopt_options", None)  # recorded by the writer, from the method's module
    if method == "collocation":
        extra["solve_s"] = sol.wall_s
        extra["transcription"] = m.transcription
    extra["solution"] = sol
    fields_ = {k: getattr(res, k) for k in VerifiedResult.__dataclass_fields__}
    return OptimizationResult(**fields_, method=method, wall_s=time.perf_counter() - t0,
                              build_s=m.build_s, nlp_variables=m.nlp_variables, extra=extra)
