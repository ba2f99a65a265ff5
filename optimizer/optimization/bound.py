"""The clairvoyant active bound, verified: solve, re-simulate from the force, decide the status.

The method is :class:`optimizer.solvers.activebound.BoundTranscription`; this module runs it
as the design optimum is run (:func:`optimizer.optimization.driver.optimize`): the lift-off
hard limit added, the NLP's limits calibrated at the start (the passive car, whose
collocation peaks read slightly below its exact ones), every re-simulated excess over a
limit backed off by warm re-solves, and the status decided by
:func:`~optimizer.optimization.driver.verify_batch` on the exact re-simulation of the
reported force samples (:func:`models.linear.simulate` with ``force``: first-order hold
between samples, stepped exactly). The a_w reported is the re-simulated one.
"""
from __future__ import annotations

import time
from typing import Any

import numpy as np
from qcar.models.linear import Simulation, simulate
from qcar.models.metrics import actuator_metrics

from ..formulation.objectives import measure_simulation
from ..formulation.problem import MEASURES, DesignProblem
from ..solvers.activebound import BoundSolution, BoundTranscription
from ..solvers.backoff import MAX_ROUNDS, over
from ..solvers.collocation import Grid
from ..solvers.solution import Solution
from .driver import calibrated_limits, hold_lift_off, verify_batch
from .result import TOLERANCE, OptimizationRun

__all__ = ["METHOD", "active_bound", "control_record", "force_simulation", "is_bound", "solve"]

#: The method name results record.
METHOD = "active-bound"


def is_bound(problem: DesignProblem) -> bool:
    """Whether the problem asks for the active bound (``--control active-bound``)."""
    control = getattr(problem.spec, "control", None)
    return getattr(control, "law", None) == METHOD


def solve(problem: DesignProblem, grid: Grid | None = None, progress=None) -> OptimizationRun:
    """The active bound its spec's control asks for (:func:`active_bound`)."""
    control = problem.spec.control
    return active_bound(problem, control.get("force_max"), control.get("rate_max"), spec=str(control),
                        grid=grid, progress=progress)


def force_simulation(problem: DesignProblem, sol: BoundSolution) -> Simulation:
    """The exact simulation of the passive car with the bound's force: the force at every
    sample of the scenario's grid (lead-in included), held linear between samples."""
    force = sol.force_at(problem.scenario.grid())
    return simulate(problem.model, problem.base, problem.scenario, force=force)


def control_record(spec: str, force_max: float, rate_max: float | None, sim: Simulation) -> dict[str, Any]:
    """The ``control`` section of ``optimum.json`` from the exact simulation (0 <= t <= T)."""
    rel = sim.signals["body_vel"][0] - sim.signals["wheel_vel"][0]
    out: dict[str, Any] = {"spec": spec, "law": METHOD,
                           "parameters": {"force_max": float(force_max),
                                          **({} if rate_max is None else {"rate_max": float(rate_max)})}}
    out.update(actuator_metrics(sim.signals["actuator_force"][0], rel, sim.scenario.dt))
    out["force_hold"] = ("first-order hold between the simulator's samples (the collocated force, "
                         "linear within each collocation interval, sampled every dt)")
    return out


def active_bound(problem: DesignProblem, force_max: float, rate_max: float | None = None, *,
                 spec: str | None = None, grid: Grid | None = None, start: np.ndarray | None = None,
                 tolerance: float = TOLERANCE, progress=None,
                 transcription: BoundTranscription | None = None) -> OptimizationRun:
    """The best force trajectory on the problem's record, verified by exact re-simulation.

    Parameters
    ----------
    problem : DesignProblem
        The passive car (its base parameters, fixed), scenario, objective and limits.
    force_max : float
        ``|d| <= force_max`` (N), >= 0.
    rate_max : float, optional
        ``|d'| <= rate_max`` (N/s).
    spec : str, optional
        The control spec as the user gave it (recorded); default built from the limits.
    grid : Grid, optional
        Collocation grid.
    start : ndarray, optional
        The force at the NLP's interval ends (N) to start from (default 0: the passive car).
    tolerance : float
        Relative excess over a limit accepted on re-simulation (the status rule).
    progress : callable, optional
        IPOPT's per-iteration progress callback.
    transcription : BoundTranscription, optional
        An NLP already built for this problem (a front reuses one).

    Returns
    -------
    OptimizationRun
        ``method`` ``active-bound``, ``values`` empty (nothing tuned), the simulation with
        ``actuator_force``, and ``control`` (:func:`control_record`).
    """
    t0 = time.perf_counter()
    problem = hold_lift_off(problem, tolerance)
    tr = transcription or BoundTranscription(problem, force_max, grid, progress)
    build_s = time.perf_counter() - t0
    limits = dict(problem.limits)
    # calibrate at the passive car, as the design NLP is at its start
    passive = tr.measure(tr.guess())
    nlp = calibrated_limits(limits, passive, problem.nominal)
    first = None if start is None else tr.guess(start)
    history: list[dict[str, Any]] = []
    iterations, solve_s = 0, 0.0
    sol = tr.solve(nlp, force_max, rate_max, first)
    rounds = 0
    while True:
        iterations += sol.iterations
        solve_s += sol.wall_s
        sim = force_simulation(problem, sol)
        resim = measure_simulation(sim, MEASURES)
        excess = over(resim, limits, tolerance)
        history.append({"nlp_limits": dict(nlp), "iterations": sol.iterations,
                        "excess": {c: resim[c] / lim - 1 for c, lim in limits.items()}})
        if not excess or not sol.success or rounds >= MAX_ROUNDS:
            break
        for c in excess:
            nlp[c] = nlp[c] * limits[c] / resim[c]
        rounds += 1
        sol = tr.solve(nlp, force_max, rate_max, sol.w)
    solution = Solution(success=sol.success, status=sol.status, code=sol.status, values={},
                        measures=sol.measures, objective=sol.objective, iterations=iterations,
                        wall_s=solve_s, w=sol.w)
    verified = verify_batch(problem, [solution], simulations=[sim], optimum="active bound",
                            active_limits=[nlp])[0]
    fields_ = {f: getattr(verified, f) for f in verified.__dataclass_fields__}
    label = spec or (f"active-bound:force_max={force_max:g}"
                     + ("" if rate_max is None else f",rate_max={rate_max:g}"))
    return OptimizationRun(**fields_, method=METHOD, wall_s=time.perf_counter() - t0, build_s=build_s,
                           nlp_variables=tr.nlp_variables, nlp_constraints=tr.nlp_constraints,
                           grid={"intervals_per_s": tr.grid.intervals_per_s, "degree": tr.grid.degree,
                                 "intervals": tr.k, "lead_in_intervals": tr.k_lead},
                           backoff_rounds=rounds, backoff=history if rounds else None, nlp_limits=nlp,
                           result_from=METHOD, solve_s=solve_s, transcription=tr,
                           control=control_record(label, force_max, rate_max, sim),
                           actuator_force=sol.force_at(problem.scenario.grid()))
