"""Optimisation driver: solve, re-simulate, verify, and decide the status.

Status rules (never optimistic):

* ``optimal``: the solver converged and the exact re-simulation meets every
  limit within ``tolerance`` (default 0.1 %);
* ``infeasible``: the solver proved or ended in local infeasibility; the
  constraints still violated at its last point are named;
* ``failed``: any other solver failure, or a converged design that violates
  a limit on re-simulation beyond the tolerance.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import Any

from qcar.models.simulate import Simulation
from qcar.models.validity import LIFT_OFF

from . import globalsearch
from .backoff import over, solve_with_backoff
from .collocation import Grid, grid_intervals
from .errors import UsageError
from .methods import make_method
from .objectives import measure_simulation
from .problem import MEASURES, DesignProblem
from .solution import Solution

#: Relative excess over a limit accepted on exact re-simulation. The peak limits
#: are razor-sharp (0.12 % of slack in the tyre-load limit moved the default
#: optimum by 1.3 %), so only a strict tolerance gives an honest answer.
TOLERANCE = 0.001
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
        The design's exact simulation of the scenario's record, every output
        signal: the files are written from it, nothing simulates the design
        again (under the stationary statistic the verification's measures are
        the numpy Lyapunov values; this record is for the files).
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


def cap_lift_off(problem: DesignProblem, tolerance: float = TOLERANCE) -> DesignProblem:
    """The problem with its tyre-load limit held below lift-off, whatever the user or the
    nominal design set (the same problem when it already is).

    A linear tyre that pulls on the road is not valid beyond a ratio of 1, so
    the limit is at most ``LIFT_OFF / (1 + tolerance)``: within the
    re-simulation tolerance the optimum stays below 1, and :func:`classify`
    rejects any design at or above it.
    """
    cap = LIFT_OFF / (1.0 + tolerance)
    if problem.limits.get("tire_load", 0.0) > cap:
        return problem.with_limits({"tire_load": cap}, {"tire_load": "lift-off (hard limit)"})
    return problem


def classify(converged: bool, solver_status: str, resim: dict[str, float],
             limits: dict[str, float], tolerance: float = TOLERANCE) -> tuple[str, str]:
    """Status and message of a solve from its re-simulated constraint values.

    ``optimal`` only when the solver converged and every limit holds on exact
    re-simulation within ``tolerance`` (relative); ``infeasible`` when the
    solver reports infeasibility or stopped with a limit violated; ``failed``
    otherwise. Never optimistic. A design whose tyre lifts off (peak tyre-load
    ratio >= 1) is never ``optimal``, whatever the limits.
    """
    excess = {c: resim[c] / lim - 1.0 for c, lim in limits.items()}
    violated = [c for c, e in excess.items() if e > tolerance]
    lift = resim.get("tire_load")
    if converged and not violated and lift is not None and lift >= LIFT_OFF:
        return "failed", (f"the tyre lifts off the road (peak tyre-load ratio {lift:.3g} >= 1) on "
                          "exact re-simulation: the linear model is not valid there, and lift-off is "
                          "a hard limit; tighten --limit tire_load or choose a smoother road")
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
           compare_nominal: bool = True, simulation=None,
           active_limits: dict[str, float] | None = None) -> VerifiedResult:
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
    simulation : Simulation, optional
        The design's exact simulation if one was already run for this check
        (the back-off's): it is not simulated again.
    active_limits : dict, optional
        The limits the method saw (calibrated or backed off): a constraint is
        active when its method value is within 0.1 % of these (default the true ones).
    """
    sim = simulation if simulation is not None else problem.simulate(solution.values)
    if problem.statistic == "stationary":
        resim = problem.evaluate(solution.values)  # the numpy Lyapunov values
    else:
        resim = measure_simulation(sim, MEASURES)
    obj_resim = problem.objective_value(resim)
    solver_vals = {n: solution.measures[n] for n in problem.measures if n in solution.measures}
    seen = active_limits if active_limits is not None else problem.limits
    active = {c: bool(solver_vals.get(c, resim[c]) >= seen[c] * (1 - 1e-3)) for c in problem.limits}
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


def calibrated_limits(limits: dict[str, float], solver: dict[str, float],
                      exact: dict[str, float]) -> dict[str, float]:
    """Limits for a solver whose measures at a design are ``solver`` where the
    exact simulator gives ``exact``: each limit scaled by that ratio, so that a
    design on a limit in the exact simulator is on it in the solver too.

    Collocation sees a peak at its collocation points only; at the default
    optimum its tyre-load peak reads 0.09 % above the exact one. Given the exact
    limits, the NLP then pushes the design off the exact optimum (from the
    shooting optimum 0.30842 m/s² to a local optimum 0.31134 m/s², measured).
    """
    out = {}
    for c, lim in limits.items():
        ok = exact.get(c, 0.0) > 0 and solver.get(c, 0.0) > 0
        out[c] = lim * solver[c] / exact[c] if ok else lim
    return out


def optimize(problem: DesignProblem, method: str = "collocation", grid: Grid | None = None,
             tolerance: float = TOLERANCE, starts: int = globalsearch.DEFAULT_STARTS,
             global_phase: bool = True, validate: int = 0,
             start: dict[str, float] | None = None, progress=None) -> OptimizationResult:
    """Solve ``problem`` and verify the optimum with the exact simulator.

    Parameters
    ----------
    problem : DesignProblem
        The resolved problem (see :func:`optimizer.problem.resolve`); it is not changed.
    method : {"collocation", "shooting", "lyapunov"}
        Direct collocation with IPOPT, or SLSQP over the exact simulator, for
        the record statistic. A stationary problem is always solved by the
        Lyapunov NLP (:mod:`optimizer.lyapunov`); ``collocation`` then means it.
    grid : Grid, optional
        Collocation grid (intervals per second, degree).
    tolerance : float
        Relative excess over a limit accepted on re-simulation.
    starts : int
        Local solves of the global phase (:func:`optimizer.globalsearch.search`).
    global_phase : bool
        Run the global phase first; without it the local solve starts from the
        nominal design. The record statistic only: the stationary NLP starts
        from the nominal design.
    validate : int
        Unseen road seeds on which a record optimum is checked
        (:mod:`optimizer.validation`); 0 turns it off.
    start : dict, optional
        Starting values of the design variables (SI, ``qcar optimize --start``);
        given, the local solve starts there and the global phase is skipped.
    progress : callable, optional
        ``progress(iteration, objective, infeasibility)`` after every solver
        iteration (:mod:`optimizer.progress`).
    """
    if problem.cases:
        from .multicase import optimize_cases

        return optimize_cases(problem, method, tolerance, classify, OptimizationResult, grid)
    if problem.statistic == "stationary":
        # the stationary statistic has one method, the Lyapunov NLP
        if method not in ("collocation", "lyapunov"):
            raise UsageError(f"--method {method} solves the record statistic only; "
                             "--statistic stationary uses the Lyapunov NLP")
        method = "lyapunov"
    elif method not in ("collocation", "shooting"):
        raise UsageError(f"unknown method '{method}' (collocation, shooting)")
    if method == "collocation":
        # a grid too fine is a usage error before any work (the global phase's simulations)
        grid_intervals(problem.scenario.duration_s, grid or Grid())
    t0 = time.perf_counter()
    extra: dict[str, Any] = {}
    problem = cap_lift_off(problem, tolerance)
    # a user's start (qcar optimize --start) replaces the global phase
    gs = (globalsearch.search(problem, starts) if global_phase and method != "lyapunov" and not start
          else None)
    if gs is not None:
        extra["global"] = {k: v for k, v in gs.describe().items() if k != "wall_s"}  # timings.json
        extra["global_s"] = gs.wall_s
    # every exact simulation of a design, every output signal: the back-off's checks and
    # the verification share them, and the files are written from them
    sims: dict[tuple, Any] = {}

    def simulation(values) -> Simulation:
        key = _design_key(values)
        if key not in sims:
            sims[key] = problem.simulate(values)
        return sims[key]

    def evaluate(values):
        return measure_simulation(simulation(values), MEASURES)

    m = make_method(method, problem, grid, progress, started=bool(start) or gs is not None)
    if method == "collocation":
        tr = m.transcription
        w_start, nlp0 = None, None
        if start:
            w_start = tr.guess(start)  # the user's start (qcar optimize --start); no global phase
        elif gs is not None:
            # start from the best candidate, with the limits corrected by the
            # collocation's bias measured there; back-off handles what remains
            w_start = tr.guess(gs.best.solution.values)
            nlp0 = calibrated_limits(problem.limits, tr.measure(w_start), gs.best.solution.measures)

        def solve(nlp_limits, previous):
            if previous is None:
                return tr.solve(nlp_limits, start=w_start)
            return m.solve(nlp_limits, previous)  # warm: primal and dual

        bo = solve_with_backoff(solve, evaluate, problem.limits, tolerance, nlp_limits=nlp0)
        sol, resim, nlp = bo.solution, bo.resim, bo.nlp_limits
        iterations = sum(h["iterations"] for h in bo.history)
        extra["backoff_rounds"] = bo.rounds
        extra["backoff"] = [{k: h[k] for k in ("nlp_limits", "excess", "iterations")} for h in bo.history]
        extra["nlp_limits"] = nlp
        extra.update({k: v for k, v in m.record().items() if k != "ipopt_options"})
        extra["solve_s"] = sum(h["wall_s"] for h in bo.history)
        extra["transcription"] = tr
        extra["result_from"] = "collocation"
        if gs is not None:
            cand = gs.best
            col_ok = sol.success and not over(resim, problem.limits, tolerance)
            cand_ok = cand.solution.success and cand.excess <= tolerance
            if cand_ok and (not col_ok or cand.objective < problem.objective_value(resim)):
                # the exact-simulator candidate is verified and better: keep it
                sol, iterations = cand.solution, cand.solution.iterations
                nlp = dict(problem.limits)
                extra["result_from"] = "global phase (shooting)"
    elif method == "lyapunov":
        sol = m.solve(problem.limits)
        iterations = sol.iterations
        extra.update({k: v for k, v in m.record().items() if k != "ipopt_options"})
        extra["solve_s"] = sol.wall_s
        extra["transcription"] = m.nlp
        extra["result_from"] = "lyapunov"
        nlp = dict(problem.limits)
    else:
        sol = gs.best.solution if gs is not None else m.solve(problem.limits, start)
        iterations = sol.iterations
        extra["simulations"] = gs.simulations if gs is not None else m.record()["simulations"]
        extra["backoff_rounds"] = 0  # it solves on the exact simulator itself
        extra["result_from"] = "global phase (shooting)" if gs is not None else "shooting"
        nlp = dict(problem.limits)
    # the record counts every solve of the back-off
    sol = replace(sol, iterations=int(iterations))
    extra["solution"] = sol
    res = verify(problem, sol, tolerance, simulation=simulation(sol.values), active_limits=nlp)
    status, msg = res.status, res.message
    if problem.statistic == "stationary":
        from .statistic import simulation_check

        check = simulation_check(problem.model, [problem.base, problem.params_for(sol.values)],
                                 problem.scenario)
        extra["simulation_check"] = check
        if status == "optimal" and not check["ok"]:
            worst = max(((k, v["rel_error"]) for d in check["designs"] for k, v in d.items()),
                        key=lambda kv: kv[1])
            status, msg = "failed", (
                f"the long simulation ({check['duration_s']:.0f} s, one road period) differs from the "
                f"Lyapunov value of {worst[0]} by {100 * worst[1]:.2f}% (tolerance "
                f"{100 * check['tolerance']:g}%): the road's band (nmin, nmax) is too narrow for the "
                "stationary idealisation; use the default band or --statistic record")
    if validate and problem.statistic == "record" and status == "optimal":
        if problem.road.random:
            from .validation import validate as run_validation

            f_nom = problem.objective_value(problem.nominal)
            gain = 100.0 * (1.0 - res.objective_resim / f_nom) if f_nom else 0.0
            extra["validation"] = run_validation(problem, sol.values, validate, gain)
        else:
            extra["validation"] = {"skipped": f"the road '{problem.scenario.road}' is deterministic: "
                                              "there are no unseen seeds"}
    fields_ = {k: getattr(res, k) for k in VerifiedResult.__dataclass_fields__}
    fields_.update(status=status, message=msg)
    return OptimizationResult(**fields_, method=method, wall_s=time.perf_counter() - t0,
                              build_s=m.build_s, nlp_variables=m.nlp_variables, extra=extra)


def _design_key(values) -> tuple:
    return tuple(sorted((k, float(v)) for k, v in values.items()))
