"""Optimisation driver: solve, re-simulate, verify, and decide the status.

Status rules (never optimistic):

* ``optimal``: the solver's status is accepted (:func:`optimizer.solvers.solution.converged`:
  SLSQP 0, or 8 when a restart finds no descent; IPOPT ``Solve_Succeeded`` or
  ``Solved_To_Acceptable_Level``), the exact re-simulation meets every limit
  within ``tolerance`` (default 0.1 %), and no verified candidate of the run
  (the global phase's, the start design) is better: the best one is reported;
* ``infeasible``: the global phase's screen found no design within the
  limits and an exact epigraph search found each violated limit out of reach
  (:func:`infeasibility_search`; the tightest value found is reported, before
  any long local solve), or the solver proved or ended in local
  infeasibility; the constraints still violated at its last point are named;
* ``failed``: any other solver failure, or a converged design that violates
  a limit on re-simulation beyond the tolerance.
"""
from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from functools import partial
from typing import Any

import numpy as np
from qcar.models.linear import Simulation
from qcar.models.metrics import METRIC_SIGNALS, batch_metrics, metric_rows
from qcar.models.nonlinear import rows_of, simulate
from qcar.models.validity import LIFT_OFF

from ..formulation.objectives import CONSTRAINTS, applies, measure_simulation
from ..formulation.problem import DesignProblem
from ..formulation.spec import global_plan, solving_method
from ..solvers import globalsearch
from ..solvers.backoff import margins, over, solve_with_backoff
from ..solvers.collocation import Grid, grid_intervals
from ..solvers.methods import make_method
from ..solvers.solution import Solution, is_active
from .result import TOLERANCE, OptimizationRun, VerifiedResult
from .status import INFEASIBLE_STATUSES as INFEASIBLE_STATUSES
from .status import OPTIMUM_OF, long_checks, verdict
from .status import classify as classify


@dataclass
class LocalSolve:
    """The local solve of ``qcar optimize``: what the method returned from the best start.

    Attributes
    ----------
    solution : Solution
        The method's result (the last back-off round's).
    resim : dict or None
        Its exact measures, where they were measured on the record (None under the
        stationary statistic: it is not weighed against the candidates).
    nlp_limits : dict
        The limits the method saw (calibrated, backed off).
    iterations : int
        Solver iterations of every round.
    solve_s : float
        Wall time of every round (s).
    backoff_rounds : int or None
        Back-off rounds (0 for a method on the exact simulator; None under the stationary statistic).
    backoff : list of dict or None
        Each round's NLP limits, excess and iterations (a method that backs off).
    """

    solution: Solution
    resim: dict[str, float] | None
    nlp_limits: dict[str, float]
    iterations: int
    solve_s: float
    backoff_rounds: int | None = None
    backoff: list[dict[str, Any]] | None = None


#: ``limit_source`` of the lift-off hard limit in ``optimum.json``.
LIFT_OFF_SOURCE = "lift-off (hard limit)"


def hold_lift_off(problem: DesignProblem, tolerance: float = TOLERANCE) -> DesignProblem:
    """The problem with the one-sided lift-off hard limit ``lift_off`` (``max f / W``)
    at most ``LIFT_OFF / (1 + tolerance)`` (the same problem when it already is, or
    when the model has no tyre force).

    The tyre leaves the road when the dynamic tyre force reaches +W on its
    unloading side (:mod:`models.validity`), where a linear tyre that pulls on
    the road is not valid; so within the re-simulation tolerance the optimum
    stays below 1, and :func:`classify` rejects any design at or above it. The
    symmetric ``tire_load`` limit (``max |f| / W``, road holding) is separate and
    not capped: a compression peak above W is a heavy load, not a lift-off.
    Under the stationary statistic the hard limit is ``K sigma`` of the tyre
    force, and is left out where that is unbounded (tyre damping).
    """
    if not applies("lift_off", problem.model) or problem.lift_off_modelled:
        return problem  # with tire_lift_off = 1 lift-off is modelled, not a limit
    if problem.statistic == "stationary" and float(problem.base.get("bt", 0.0)) > 0:
        return problem
    cap = LIFT_OFF / (1.0 + tolerance)
    if problem.limits.get("lift_off", math.inf) > cap:
        return problem.with_limits({"lift_off": cap}, {"lift_off": LIFT_OFF_SOURCE})
    return problem


def resimulate(problem: DesignProblem, designs: Sequence[Mapping[str, float]]
               ) -> tuple[list[dict[str, float]], list[dict[str, float]]]:
    """Exact-simulator measures and flattened record metrics of many designs (one batch).

    Under the stationary statistic the measures are the numpy Lyapunov values
    (:meth:`DesignProblem.evaluate`); the metrics stay those of the scenario's record.
    """
    _, measures, metrics = _simulate_batch(problem, designs)
    return measures, metrics


def _simulate_batch(problem: DesignProblem, designs: Sequence[Mapping[str, float]]):
    """(the batch's simulation, every design's exact measures, its metrics rows)."""
    arrays = problem.batch_params(designs)
    outputs = tuple(dict.fromkeys(METRIC_SIGNALS + ("seat_acc", "seat_defl", "susp_defl", "tire_force")))
    law = {} if problem.control.passive else {"control": problem.control}
    sim = simulate(problem.model, arrays, problem.scenario, outputs=outputs, **law)
    metrics = metric_rows(batch_metrics(sim), sim.static_load)
    for row in metrics:
        row["tire_load_rms_ratio"] = row["tire_load_rms"] / row["tire_static_load"]
    if problem.statistic == "stationary":
        measures = [problem.evaluate(d) for d in designs]
    else:
        measures = [measure_simulation(sim, problem.measure_names, index=i) for i in range(len(designs))]
    return sim, measures, metrics


def _one_of(sim: Simulation, i: int) -> Simulation:
    """Design ``i`` of a batch's simulation, as a simulation of one design (views, no copy)."""
    return rows_of(sim, i, i + 1)


def verify_batch(problem: DesignProblem, solutions: Sequence[Solution],
                 limits: Sequence[Mapping[str, float]] | None = None, tolerance: float = TOLERANCE,
                 *, compare_nominal: bool = False, simulations: Sequence[Simulation] | None = None,
                 resim: Sequence[Mapping[str, float]] | None = None,
                 metrics: Sequence[Mapping[str, float]] | None = None,
                 active_limits: Sequence[Mapping[str, float]] | None = None,
                 optimum: str = "collocation", found: str = "converged",
                 long_check: bool = False) -> list[VerifiedResult]:
    """Verify many designs at once: re-simulate them (one batch), judge, margins.

    The one verification path of ``qcar optimize`` (:func:`verify`) and the three
    front methods (their points): every design is judged by :func:`verdict` on
    its exact measures against its own limits, exactly as it would be alone (load
    cases are judged by the same :func:`verdict`, over every case at once:
    :mod:`.multicase`).

    Parameters
    ----------
    problem : DesignProblem
        The problem (its model, scenario, statistic and objective).
    solutions : sequence of Solution
        What the method returned, one per design.
    limits : sequence of dict, optional
        The limits each design is held to (a front point's own); default the
        problem's for every design.
    tolerance : float
        Relative excess over a limit accepted on re-simulation.
    compare_nominal : bool
        A converged design worse than a feasible nominal design is ``failed``
        (``qcar optimize``); a front point that costs comfort by design is not.
    simulations : sequence of Simulation, optional
        Each design's exact simulation if one was already run for this check
        (the back-off's): it is not simulated again.
    resim, metrics : sequence of dict, optional
        Each design's exact measures (and metrics rows) if the caller already
        re-simulated them in a batch of its own (a sweep's back-off and seeding
        read them before the verdict): nothing is simulated here.
    active_limits : sequence of dict, optional
        The limits the method saw (calibrated or backed off): a constraint is
        active when its method value is within 0.1 % of these (default the true ones).
    optimum, found : str
        What found the designs and how, as :func:`classify`'s messages name it
        (:data:`OPTIMUM_OF`).
    long_check : bool
        Under the stationary statistic, also simulate the nominal design and every design
        over one road period (:func:`long_checks`, one batch): an optimum that disagrees
        with its Lyapunov values is ``failed``.

    Returns
    -------
    list of VerifiedResult
        One per design, in order.
    """
    n = len(solutions)
    held = [dict(problem.limits)] * n if limits is None else [dict(lim) for lim in limits]
    sims: list[Simulation | None] = [None] * n
    rows: list[dict[str, float]] = [{}] * n if metrics is None else [dict(r) for r in metrics]
    if resim is not None:
        measured = [dict(m) for m in resim]
    elif simulations is not None:
        sims = list(simulations)
        measured = [problem.evaluate(s.values) if problem.statistic == "stationary"  # numpy Lyapunov
                    else measure_simulation(sim, problem.measure_names) for s, sim in zip(solutions, sims)]
    elif n:
        batch, measured, rows = _simulate_batch(problem, [s.values for s in solutions])
        sims = [_one_of(batch, i) for i in range(n)]
    else:
        measured = []
    f_nominal = problem.objective_value(problem.nominal) if compare_nominal else None
    checks: list[dict[str, Any] | None] = (long_checks(problem, [s.values for s in solutions])
                                           if long_check and problem.statistic == "stationary" and n
                                           else [None] * n)
    out = []
    for i, (sol, m, lim) in enumerate(zip(solutions, measured, held)):
        obj = problem.objective_value(m)
        solver_vals = {k: sol.measures[k] for k in problem.measures if k in sol.measures}
        seen = active_limits[i] if active_limits is not None else lim
        active = {c: is_active(solver_vals.get(c, m[c]), seen[c]) for c in lim}
        status, msg = verdict(sol, m, lim, tolerance, optimum, found, objective=obj,
                              nominal=problem.nominal if compare_nominal else None,
                              nominal_objective=f_nominal, checks=[(None, checks[i])],
                              lift_off_modelled=problem.lift_off_modelled)
        out.append(VerifiedResult(problem=problem, solution=sol, status=status, message=msg, resim=m,
                                  solver_values=solver_vals, objective_resim=obj, active=active,
                                  simulation=sims[i], tolerance=tolerance, limits=lim,
                                  margins=margins(m, lim), metrics=rows[i], simulation_check=checks[i]))
    return out


def verify(problem: DesignProblem, solution: Solution, tolerance: float = TOLERANCE,
           compare_nominal: bool = True, simulation=None,
           active_limits: dict[str, float] | None = None,
           optimum: str = "collocation", long_check: bool = False) -> VerifiedResult:
    """Re-simulate ``solution``'s design once with the exact stepper (every output
    signal, for the files) and decide its status: :func:`verify_batch` of one design.

    ``simulation``: the design's exact simulation if one was already run for this
    check (the back-off's). The other parameters are :func:`verify_batch`'s.
    """
    sim = simulation if simulation is not None else problem.simulate(solution.values)
    return verify_batch(problem, [solution], None, tolerance, compare_nominal=compare_nominal,
                        simulations=[sim], optimum=optimum, long_check=long_check,
                        active_limits=None if active_limits is None else [active_limits])[0]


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


#: Starts of the infeasibility search per violated limit: the nominal design and the
#: screened designs of smallest measure under the other limits.
INFEASIBILITY_STARTS = 2


def _amount(value: float, unit: str) -> str:
    return f"{value:.5g}" + ("" if unit == "-" else f" {unit}")


def infeasibility_search(problem: DesignProblem, cloud: globalsearch.Cloud,
                         tolerance: float = TOLERANCE
                         ) -> tuple[dict[str, Any], globalsearch.Candidate] | None:
    """The tightest reachable value of each violated limit, when the screen found no design.

    For each limit that neither the nominal design nor any screened design meets
    (or, if each is met by some design, those the least violating design
    breaks), the exact epigraph search of the front's tight end
    (:func:`optimizer.solvers.frontseed.tightest_exact`: minimise the measure with every
    sample constrained and the other limits held, SLSQP on the exact simulator)
    runs from :data:`INFEASIBILITY_STARTS` starts side by side: the nominal design
    and the screened designs of smallest measure under the other limits.

    Returns
    -------
    (record, candidate) or None
        ``None`` when the search does not show the limits out of reach: some
        start reached a violated limit within ``tolerance`` with the others
        held (a design within every limit exists), or no start held the other
        limits (nothing to claim); the local solves then run as usual. Else the
        ``optimum.json`` ``infeasibility`` record {limit, unit, value,
        tightest_found, starts, design} of the limit farthest out of reach
        (with ``searched``, every limit's, when there are several), and the
        design it came from as a candidate, measured exactly.
    """
    from ..solvers import frontseed, lockstep

    limits = problem.limits
    names = problem.design
    nominal = {n: float(min(max(problem.base[n], problem.bounds[n][0]), problem.bounds[n][1]))
               for n in names}
    gap = {c: float(np.min(cloud.measures[c]) / lim - 1.0) for c, lim in limits.items()}
    violated = [c for c, lim in limits.items()
                if gap[c] > globalsearch.FEASIBLE_EXCESS
                and problem.nominal[c] / lim - 1.0 > globalsearch.FEASIBLE_EXCESS]
    if not violated:  # each limit alone is met somewhere, all at once nowhere
        i = int(np.argmin(cloud.excess(limits)))
        violated = [c for c, lim in limits.items()
                    if cloud.measures[c][i] / lim - 1.0 > globalsearch.FEASIBLE_EXCESS]
    found = []
    stats = lockstep.Stats()  # the searches' simulations, for solver.simulations
    for c in violated:
        others = {k: v for k, v in limits.items() if k != c}
        by_measure = replace(problem, objective=((c, 1.0),))
        starts = [d for d, _ in frontseed.starts_for(cloud, by_measure, others, INFEASIBILITY_STARTS - 1,
                                                     [nominal])]
        # side by side, one batched simulation a round (optimizer.solvers.lockstep)
        runs = lockstep.run([partial(frontseed.tightest_exact, problem, others, c, d) for d in starts],
                            stats)
        held = [(value, design) for value, design, ok in runs if ok]
        if not held:
            return None  # no start held the other limits: no claim
        value, design = min(held, key=lambda vd: vd[0])
        if value <= limits[c] * (1.0 + tolerance):
            return None  # within this limit and the others: the problem is feasible
        found.append({"limit": c, "unit": CONSTRAINTS[c].unit, "value": limits[c],
                      "tightest_found": value, "starts": len(starts), "design": design})
    if not found:
        return None
    record = dict(max(found, key=lambda r: r["tightest_found"] / r["value"]))
    if len(found) > 1:
        record["searched"] = found
    # the design it came from, measured exactly: what the run reports as its last point
    design = record["design"]
    meas = problem.evaluate(design)
    sol = Solution(success=False, status="infeasible (epigraph search on the exact simulator)",
                   values=dict(design), measures=meas, objective=problem.objective_value(meas),
                   iterations=0, wall_s=0.0, evaluations=stats.designs + 1)
    exc = max((meas[k] / v - 1.0 for k, v in limits.items()), default=0.0)
    return record, globalsearch.Candidate(sol, dict(nominal), "infeasibility search",
                                          sol.objective, exc)


def infeasibility_message(record: dict[str, Any]) -> str:
    """``no design found with susp_defl <= 0.012 m; the tightest found is 0.014615 m with
    the other limits held`` (one clause per searched limit), and what to do."""
    parts = [f"no design found with {r['limit']} <= {_amount(r['value'], r['unit'])}; the tightest "
             f"found is {_amount(r['tightest_found'], r['unit'])} with the other limits held"
             for r in record.get("searched", [record])]
    return "; ".join(parts) + " (loosen that limit or widen --bounds)"

def start_candidate(problem: DesignProblem, start: dict[str, float], evaluate) -> globalsearch.Candidate:
    """The user's start design as a candidate, as it is (source ``start``): no solver
    returned it, so it is judged by its exact re-simulation alone.

    ``evaluate(values)`` gives the design's exact measures (the driver's shared
    simulations).
    """
    meas = evaluate(start)
    sol = Solution(success=True, status="the start design (no solve; verified on the exact simulator)",
                   values=dict(start), measures=dict(meas), objective=problem.objective_value(meas),
                   iterations=0, wall_s=0.0, code=None)
    exc = max((-m for m in margins(meas, problem.limits).values()), default=0.0)
    return globalsearch.Candidate(sol, dict(start), "start", sol.objective, exc)


def best_verified(cands: list[globalsearch.Candidate], tolerance: float = TOLERANCE
                  ) -> globalsearch.Candidate | None:
    """The best candidate that converged and holds every limit within ``tolerance`` on
    exact re-simulation (None: none does); the first of equals."""
    held = [c for c in cands if c.solution.success and c.excess <= tolerance]
    return min(held, key=lambda c: c.objective) if held else None


#: ``solver.result_from`` of a candidate that wins, by its source.
RESULT_FROM = {"start": "start"}


def optimize(problem: DesignProblem, method: str | None = None, grid: Grid | None = None,
             tolerance: float = TOLERANCE, starts: int | None = None,
             global_phase: bool | None = None, validate: int = 0,
             start: dict[str, float] | None = None, progress=None) -> OptimizationRun:
    """Solve ``problem`` and verify the optimum with the exact simulator.

    The status rule (README, Status): ``optimal`` when the solver's status is
    accepted (:func:`optimizer.solvers.solution.converged`), every limit holds on exact
    re-simulation within ``tolerance``, and no verified candidate is better: the
    local solve's result, the global phase's candidates and the start design are
    all candidates, and the best verified one is reported (``result_from``).

    Parameters
    ----------
    problem : DesignProblem
        The resolved problem (see :func:`optimizer.formulation.problem.resolve`); it is not changed.
    method : {"collocation", "shooting", "lyapunov"}
        Direct collocation with IPOPT, or SLSQP over the exact simulator, for
        the record statistic. A stationary problem is always solved by the
        Lyapunov NLP (:mod:`optimizer.solvers.lyapunov`); ``collocation`` then means it.
    grid : Grid, optional
        Collocation grid (intervals per second, degree).
    tolerance : float
        Relative excess over a limit accepted on re-simulation.
    starts : int, optional
        Local solves of the global phase (:func:`optimizer.solvers.globalsearch.search`;
        default :data:`optimizer.solvers.globalsearch.DEFAULT_STARTS`).
    global_phase : bool, optional
        Run the global phase first. Default (None): on for one record scenario,
        off with a ``start`` (:func:`optimizer.formulation.spec.global_plan`, the rule
        shared with the command line: an option that would be ignored is a
        :class:`UsageError`).
    validate : int
        Unseen road seeds on which a record optimum is checked
        (:mod:`optimizer.optimization.validation`); 0 turns it off.
    start : dict, optional
        Starting values of the design variables (SI, ``qcar optimize --start``):
        the local solve starts there, and the design itself is a candidate; with
        the global phase, also one more start of its local solves.
    progress : callable, optional
        ``progress(iteration, objective, infeasibility)`` after every solver
        iteration (:mod:`optimizer.execution.progress`).
    """
    global_phase, starts = global_plan(global_phase, starts, bool(start), problem.statistic,
                                       bool(problem.cases))
    method = solving_method(method, problem.statistic, bool(problem.cases))
    if problem.cases:
        from .multicase import optimize_cases

        return optimize_cases(problem, method, tolerance, grid)
    if method == "collocation":
        # a grid too fine is a usage error before any work (the global phase's simulations)
        grid_intervals(problem.scenario.duration_s, grid or Grid())
    t0 = time.perf_counter()
    problem = hold_lift_off(problem, tolerance)
    gs = (globalsearch.search(problem, globalsearch.DEFAULT_STARTS if starts is None else starts,
                              extra=start or None,
                              infeasible=partial(infeasibility_search, problem, tolerance=tolerance))
          if global_phase else None)
    record: dict[str, Any] = {}  # the OptimizationRun's record fields
    if gs is not None:
        record.update(global_search={k: v for k, v in gs.describe().items() if k != "wall_s"},
                      global_s=gs.wall_s)  # the wall time is for timings.json only
    if gs is not None and gs.infeasibility is not None:
        # the screen and the epigraph search found the limits out of reach: said in seconds,
        # before any long local solve (nothing is built)
        return _infeasible(problem, gs, method, tolerance, record, t0)
    simulation, evaluate = _shared_simulations(problem)
    # the candidates besides the local solve: the global phase's, and the start design as it is
    cands = list(gs.candidates) if gs is not None else []
    if start:
        cands.append(start_candidate(problem, start, evaluate))
        # what optimum.json's "start" records of it: its exact objective and largest excess
        record["start"] = {"objective": cands[-1].objective, "max_excess": cands[-1].excess}
    # the local solve starts from the best verified candidate (else the global phase's best)
    first = best_verified(cands, tolerance) or (gs.best if gs is not None else None)
    if first is None and cands:
        first = cands[0]  # the start design, whatever its limits
    m = make_method(method, problem, grid, progress, started=first is not None)
    local = _local_solve(m, problem, first, start, evaluate, tolerance, gs)
    mrec = m.record()
    record.update(grid=mrec.grid, nlp_constraints=mrec.nlp_constraints,
                  simulations=gs.simulations if gs is not None and m.exact else mrec.simulations,
                  transcription=mrec.nlp)
    if local is not None:
        record.update(backoff_rounds=local.backoff_rounds, backoff=local.backoff, solve_s=local.solve_s,
                      result_from=m.name)
        if local.backoff is not None:  # the limits the back-off left the NLP with
            record["nlp_limits"] = local.nlp_limits
    elif problem.statistic == "record":
        record["backoff_rounds"] = 0  # the global phase's local solves are on the exact simulator
    sol, nlp, iterations, result_from, f_local = _choose(problem, local, cands, gs, tolerance)
    record["result_from"] = result_from or record.get("result_from")
    # the record counts every solve of the back-off
    sol = replace(sol, iterations=int(iterations))
    res = verify(problem, sol, tolerance, simulation=simulation(sol.values), active_limits=nlp,
                 optimum=OPTIMUM_OF.get(record["result_from"], "SLSQP"), long_check=True)
    status, msg = res.status, res.message
    if status == "optimal" and record["result_from"] == "start":
        lost = ("" if local is None else f" (the local solve's verified objective: {f_local:.6g})"
                if f_local is not None else " (the local solve's result did not verify)")
        msg = ("the start design is the best verified candidate: it meets every limit on exact "
               "re-simulation, and no solve from it found a better verified design" + lost)
    if validate and problem.statistic == "record" and status == "optimal":
        record["validation"] = _validation(problem, sol, res, validate)
    fields_ = {k: getattr(res, k) for k in VerifiedResult.__dataclass_fields__}
    fields_.update(status=status, message=msg)
    if problem.control.semi_active:  # the tuned law (its spec with the tuned gains) and its force
        from qcar.models.metrics import control_document

        record["control"] = control_document(res.simulation)
    return OptimizationRun(**fields_, method=method, wall_s=time.perf_counter() - t0,
                              build_s=m.build_s, nlp_variables=m.nlp_variables, **record)


def _shared_simulations(problem: DesignProblem):
    """``(simulation, evaluate)``: every exact simulation of a design, every output signal,
    run once and kept: the back-off's checks and the verification share them, and the
    files are written from them."""
    sims: dict[tuple, Simulation] = {}

    def simulation(values) -> Simulation:
        key = _design_key(values)
        if key not in sims:
            sims[key] = problem.simulate(values)
        return sims[key]

    def evaluate(values):
        return measure_simulation(simulation(values), problem.measure_names)

    return simulation, evaluate


def _local_solve(m, problem: DesignProblem, first: globalsearch.Candidate | None,
                 start: dict[str, float] | None, evaluate, tolerance: float,
                 gs: globalsearch.GlobalSearch | None) -> LocalSolve | None:
    """The local solve of method ``m`` (:class:`optimizer.solvers.methods.Method`), through its protocol.

    A method whose measures are not the exact ones (collocation) starts from the first
    candidate's guess, with the limits calibrated by its bias there, and is backed off
    until the exact re-simulation holds them (:func:`optimizer.solvers.backoff.solve_with_backoff`).
    An exact method solves once from the start design (or the nominal one); after the
    global phase, whose local solves were already its own (shooting), it solves no more
    (None).
    """
    if not m.exact:
        point = m.guess(first.solution.values) if first is not None else None
        nlp0 = (calibrated_limits(problem.limits, m.measure(point), first.solution.measures)
                if first is not None else None)

        def solve(nlp_limits, previous):
            return m.solve(nlp_limits, point if previous is None else m.warm(previous))

        bo = solve_with_backoff(solve, evaluate, problem.limits, tolerance, nlp_limits=nlp0)
        return LocalSolve(bo.solution, bo.resim, bo.nlp_limits,
                          iterations=sum(h["iterations"] for h in bo.history),
                          solve_s=sum(h["wall_s"] for h in bo.history), backoff_rounds=bo.rounds,
                          backoff=[{k: h[k] for k in ("nlp_limits", "excess", "iterations")}
                                   for h in bo.history])
    if gs is not None:
        return None  # the global phase's local solves are the method's own
    sol = m.solve(problem.limits, m.guess(start) if start else None)
    record = problem.statistic == "record"
    return LocalSolve(sol, evaluate(sol.values) if record else None, dict(problem.limits),
                      iterations=sol.iterations, solve_s=sol.wall_s, backoff_rounds=0 if record else None)


def _choose(problem: DesignProblem, local: LocalSolve | None, cands: list[globalsearch.Candidate],
            gs: globalsearch.GlobalSearch | None, tolerance: float):
    """The reported design: the best verified of the local solve's result and the candidates.

    Returns ``(solution, the limits its method saw, iterations, result_from or None for
    the local solve's, the local solve's verified objective or None)``.
    """
    if local is not None:
        sol, resim, nlp, iterations = local.solution, local.resim, local.nlp_limits, local.iterations
        local_ok = resim is not None and sol.success and not over(resim, problem.limits, tolerance)
        f_local = problem.objective_value(resim) if local_ok else None
    else:
        local_ok, f_local, iterations = False, None, 0
    win = best_verified(cands, tolerance)
    if win is not None and (not local_ok or win.objective < f_local * (1 - 1e-9)):
        # an exact-simulator candidate is verified and better: keep it
        its = win.solution.iterations if win.source != "start" else iterations
        return (win.solution, dict(problem.limits), its,
                RESULT_FROM.get(win.source, "global phase (shooting)"), f_local)
    if local is None:  # nothing verified: the global phase's best, judged as it is
        sol = gs.best.solution
        return sol, dict(problem.limits), sol.iterations, "global phase (shooting)", f_local
    return sol, nlp, iterations, None, f_local


def _validation(problem: DesignProblem, sol: Solution, res: VerifiedResult, validate: int) -> dict[str, Any]:
    """The record optimum checked on ``validate`` unseen road seeds
    (:mod:`optimizer.optimization.validation`);
    a deterministic road has none."""
    if not problem.road.random:
        return {"skipped": f"the road '{problem.scenario.road}' is deterministic: "
                           "there are no unseen seeds"}
    from .validation import validate as run_validation

    f_nom = problem.objective_value(problem.nominal)
    gain = 100.0 * (1.0 - res.objective_resim / f_nom) if f_nom else 0.0
    return run_validation(problem, sol.values, validate, gain)


def _infeasible(problem: DesignProblem, gs: globalsearch.GlobalSearch, method: str, tolerance: float,
                record: dict[str, Any], t0: float) -> OptimizationRun:
    """The ``infeasible`` result of a global phase whose infeasibility search found the
    limits out of reach: the design of the tightest value found, verified exactly."""
    sol = gs.best.solution
    res = verify(problem, sol, tolerance)
    fields_ = {k: getattr(res, k) for k in VerifiedResult.__dataclass_fields__}
    fields_.update(status="infeasible", message=infeasibility_message(gs.infeasibility))
    return OptimizationRun(**fields_, method=method, wall_s=time.perf_counter() - t0,
                              build_s=0.0, nlp_variables=0, infeasibility=gs.infeasibility, backoff_rounds=0,
                              result_from="global phase (infeasibility search)",
                              simulations=gs.simulations, **record)


def _design_key(values) -> tuple:
    return tuple(sorted((k, float(v)) for k, v in values.items()))
