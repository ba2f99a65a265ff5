"""The epsilon-constraint sweep: one NLP, two warm-started chains, one batched verification,
the back-off of points over a limit (:mod:`optimizer.solvers.backoff`), and the seeding of every
point from the global phase's screen (:mod:`optimizer.solvers.frontseed`)."""
from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..execution.executor import Executor, report
from ..optimization.driver import TOLERANCE, calibrated_limits, resimulate, verify_batch
from ..solvers import frontseed, globalsearch
from ..solvers.backoff import over, solve_with_backoff
from ..solvers.methods import Method, make_method
from ..solvers.solution import Solution
from .front import Front, Point, assemble, with_tradeoff
from .settings import DEFAULT_POINTS
from .solves import RELAX_FACTOR, check_binds, loosest, tightest

#: The tight end point's limit, relative to the smallest feasible value.
TIGHT_MARGIN = 1e-3


#: At most this many processes solve at once (two range solves, then two chains).
MAX_JOBS = 2

#: State of a solving process: the sweep's collocation method. Set in the parent
#: before the executor's worker processes fork, so they inherit the built NLP.
_WORKER: dict[str, Any] = {}


def default_jobs() -> int:
    """Processes used by default: :data:`MAX_JOBS`, or fewer CPUs."""
    return max(1, min(MAX_JOBS, os.cpu_count() or 1))


def _task(call):
    """Run one ``(function, args)`` task in a worker (or here, for one job)."""
    fn, args = call
    return fn(*args)


def _task_loosest(limits, tradeoff, start=None):
    out = loosest(_WORKER["method"], limits, tradeoff, start)
    report("loose end")
    return out


def _task_tightest(limits, tradeoff):
    out = tightest(_WORKER["method"], limits, tradeoff)
    report("tight end")
    return out


def _task_chain(limits, tradeoff, todo, seed):
    """Solve ``todo`` [(index, limit)] in order, each point warm-started (primal
    and dual) from the last converged one. The first starts from ``seed``: a
    converged :class:`Solution` (the relaxed optimum: warm), a primal point
    (an array: the epigraph optimum), or, if None, the nominal design (cold).
    A warm solve that does not converge within
    :data:`optimizer.solvers.collocation.WARM_MAX_ITER` iterations is restarted cold
    from the nominal design."""
    method = _WORKER["method"]
    last = None if seed is None or isinstance(seed, np.ndarray) else seed
    out = []
    for i, lim_val in todo:
        lim = dict(limits)
        lim[tradeoff] = lim_val
        if last is not None:
            sol, start = method.solve(lim, last), "warm"
            if not sol.success:  # a bad start: restart cold, count both
                warm = sol
                sol = method.solve(lim)
                sol.iterations += warm.iterations
                sol.wall_s += warm.wall_s
                start = "warm, cold restart"
        elif seed is not None:
            sol, start = method.solve(lim, seed), "epigraph"
        else:
            sol, start = method.solve(lim), "cold"
        if sol.success:
            last = sol
        out.append((i, sol, start))
        report(f"point {i}")
    return out


def compute(problem, tradeoff: str, points: int = DEFAULT_POINTS,
            range_: tuple[float, float] | None = None, grid=None,
            progress: Callable[[str], None] | None = None, tolerance: float | None = None,
            jobs: int | None = None, global_phase: bool = True, starts: int | None = None) -> Front:
    """Compute the front of ``problem``'s objective against ``tradeoff``.

    Parameters
    ----------
    problem : DesignProblem
        The resolved problem (:func:`optimizer.formulation.problem.resolve`); it is not
        changed (the trade-off constraint is added to a copy's limits).
    tradeoff : str
        A constraint name (:data:`optimizer.formulation.objectives.CONSTRAINTS`).
    points : int
        Number of points (>= 2), equally spaced in the limit.
    range_ : (lo, hi), optional
        Limits of the tightest and loosest point; found automatically if None.
    grid : Grid, optional
        Collocation grid.
    progress : callable, optional
        Called with a short label after each solve (for a progress bar).
    tolerance : float, optional
        Relative excess over a limit accepted on re-simulation (default the
        driver's, 0.1 %); a converged point over it is backed off first.
    jobs : int, optional
        Processes for the solves (default: :data:`MAX_JOBS` or the number of
        CPUs if fewer). The two range solves, then the two chains, run side by
        side; the front is the same for any value.
    global_phase : bool
        Run :func:`optimizer.solvers.globalsearch.search` with the trade-off relaxed
        first: the loose end starts from its best candidate, and every NLP
        limit of the other constraints is calibrated there (see
        :func:`optimizer.optimization.driver.calibrated_limits`). Only with an automatic range.
        It also finds the tight end again on the exact simulator (the range starts
        there, the tight chain's limits calibrated there) and seeds every point
        from the phase's Sobol screen (:func:`optimizer.solvers.frontseed.improve` and
        :func:`optimizer.solvers.frontseed.carry_tighter`).
    starts : int, optional
        Local solves of the global phase (default its own).

    The steps: the global phase (:func:`_global_start`), the range and the two chains
    in worker processes (:func:`_solve_points`), the exact re-simulation and the
    back-off of points over a limit (:func:`_backoff`), the global candidate and the
    seeding from the screen (:func:`_keep_candidate`, :func:`_seed`), and the
    verification of :func:`.front.assemble`.

    Raises
    ------
    SolverFailure
        When the range cannot be found (the other limits are infeasible, or
        the trade-off measure does not conflict with the objective).
    """
    tol = TOLERANCE if tolerance is None else tolerance
    tick = progress or (lambda _label: None)
    t_all = time.perf_counter()
    problem = with_tradeoff(problem, tradeoff)  # a new problem, a copy: the caller's is unchanged
    # every chain warm-starts: the warm solver is built once, for all workers
    method = make_method("lyapunov" if problem.statistic == "stationary" else "collocation", problem, grid,
                         warm=True)
    limits = method.limits()
    others = {c: v for c, v in limits.items() if c != tradeoff}
    timing = {"build_s": method.build_s}
    gs, w_loose = None, None
    if global_phase and range_ is None and problem.statistic == "record":
        gs, w_loose, limits = _global_start(problem, method, limits, tradeoff, starts)
        timing["global_s"] = gs.wall_s
    if jobs is None:  # a stationary solve takes milliseconds: forking would cost more
        jobs = 1 if problem.statistic == "stationary" else default_jobs()
    chains = _solve_points(problem, method, limits, others, tradeoff, points, range_, gs, w_loose,
                           jobs, tick, timing)
    pts = [Point.of(i, chains.grid_limits[i], start, sol) for i, sol, start in chains.solved]
    sols = {i: sol for i, sol, _ in chains.solved}
    t0 = time.perf_counter()
    measures, metrics = resimulate(problem, [p.values for p in pts] + [{}])
    t1 = time.perf_counter()
    backed = _backoff(method, problem, pts, sols, measures, others, tradeoff, tol,
                      [chains.tight_limits or limits if k < chains.half else limits for k in range(len(pts))])
    timing["backoff_s"] = time.perf_counter() - t1
    if backed:  # the backed-off points' metrics, in one more batch
        m2, r2 = resimulate(problem, [pts[k].values for k in backed])
        for k, m, row in zip(backed, m2, r2):
            measures[k], metrics[k] = m, row
    if gs is not None and chains.relaxed is not None:
        _keep_candidate(problem, pts[-1], gs.best, measures, metrics, len(pts) - 1,
                        {**others, tradeoff: pts[-1].limit}, tol)
    t1 = time.perf_counter()
    if gs is not None and gs.cloud is not None:
        _seed(problem, gs.cloud, pts, measures, metrics, others, tradeoff, tol, jobs)
    timing["seed_s"] = time.perf_counter() - t1
    rec = method.record()
    return assemble(problem, tradeoff, pts, measures, metrics, others, tol, range_=chains.range,
                    range_source=chains.info["source"], range_info=chains.info, timing=timing,
                    started=(t0, t_all), grid=rec.grid, nlp_variables=method.nlp_variables,
                    nlp_constraints=int(rec.nlp_constraints),
                    global_search=None if gs is None else {k: v for k, v in gs.describe().items()
                                                           if k != "wall_s"},
                    nlp_limits={c: v for c, v in limits.items() if c != tradeoff})


@dataclass
class Chains:
    """What the range solves and the two chains gave (:func:`_solve_points`).

    ``solved``: ``(index, solution, how it started)`` of every point, by index;
    ``grid_limits``: every point's trade-off limit; ``range`` and ``info``: the range
    and its record; ``relaxed``: the loose end's solve (the last point) or None;
    ``half``: the points of the tight chain; ``tight_limits``: its NLP limits, when
    calibrated at the exact tight end (else None)."""

    solved: list[tuple[int, Solution, str]]
    grid_limits: list[float]
    range: tuple[float, float]
    info: dict[str, Any]
    relaxed: Solution | None
    half: int
    tight_limits: dict[str, float] | None


def _solve_points(problem, method: Method, limits, others, tradeoff: str, points: int, range_, gs, w_loose,
                  jobs: int, tick, timing: dict[str, float]) -> Chains:
    """The range (the loose and the tight end, side by side, unless given) and every point
    by the two chains that meet in the middle, in ``jobs`` worker processes that inherit the
    built method; ``timing`` gets ``range_s`` and ``sweep_s``."""
    relaxed, w_start, tight_limits = None, None, None
    _WORKER.clear()
    _WORKER["method"] = method  # before the executor forks its workers: they inherit the NLP
    executor = Executor(jobs)
    try:
        t0 = time.perf_counter()
        if range_ is None:
            relaxed, lo, hi, w_start, tight_limits, info = _auto_range(
                executor, problem, method, limits, others, tradeoff, gs, w_loose, tick)
        else:
            (lo, hi), info = range_, {"source": "user"}
        timing["range_s"] = time.perf_counter() - t0
        grid_limits = [float(v) for v in np.linspace(lo, hi, points)]
        t0 = time.perf_counter()
        todo = list(enumerate(grid_limits))
        if relaxed is not None:
            todo = todo[:-1]             # the relaxed solve is the last point
        half = (len(todo) + 1) // 2
        chains = [(_task_chain, (tight_limits or limits, tradeoff, todo[:half], w_start)),
                  (_task_chain, (limits, tradeoff, todo[half:][::-1], relaxed))]
        solved = [r for chain in executor.map(_task, chains, tick) for r in chain]
    finally:
        executor.close()
        _WORKER.clear()
    if relaxed is not None:
        solved.append((points - 1, relaxed, "relaxed" if w_loose is None else "relaxed, global candidate"))
    timing["sweep_s"] = time.perf_counter() - t0
    return Chains(sorted(solved, key=lambda r: r[0]), grid_limits, (float(lo), float(hi)), info, relaxed,
                  half, tight_limits)


def _auto_range(executor, problem, method: Method, limits, others, tradeoff: str, gs, w_loose, tick):
    """The automatic range: the loose end (:func:`.solves.loosest`) and the tight end
    (:func:`.solves.tightest`) solved side by side, the tight end found again on the exact
    simulator after a global phase (:func:`_tightest_exact`).

    Returns ``(the relaxed solve, lo, hi, the tight chain's start point, its NLP limits or
    None, range_info)``.
    """
    (relaxed, relax), (lo_min, epi_at, epi) = executor.map(
        _task, [(_task_loosest, (limits, tradeoff, w_loose)), (_task_tightest, (limits, tradeoff))],
        tick)
    hi = float(relaxed.measures[tradeoff])
    w_start, tight_limits = epi_at.point, None
    exact = None if gs is None else _tightest_exact(problem, method, gs.cloud, others, tradeoff,
                                                    epi_at.design)
    if exact is not None:  # the range in the exact simulator's terms (frontseed.tightest)
        lo_min, w_start, tight_limits = exact
    lo = lo_min * (1 + TIGHT_MARGIN)
    info = {"source": "auto", "tightest_feasible": lo_min, "tight_margin": TIGHT_MARGIN,
            "tightest_by": "collocation epigraph" if exact is None else
            "collocation epigraph, then SLSQP epigraph on the exact simulator",
            "loosest_active": hi, "relaxed_limit": relax,
            "relaxed_solve": {"status": relaxed.status, "iterations": relaxed.iterations},
            "epigraph_solve": {k: v for k, v in epi.items() if k != "wall_s"}}
    check_binds(tradeoff, lo_min, lo, hi)
    return relaxed, lo, hi, w_start, tight_limits, info


def _global_start(problem, method: Method, limits, tradeoff, starts):
    """The global phase with the trade-off relaxed: (its result, the method's guess at its
    best candidate, where the loose end starts, the NLP limits with the other constraints
    calibrated there)."""
    relaxed = dict(limits)
    relaxed[tradeoff] = RELAX_FACTOR * problem.nominal[tradeoff]
    gs = globalsearch.search(problem.with_limits(relaxed),
                             globalsearch.DEFAULT_STARTS if starts is None else starts,
                             screen=frontseed.SCREEN)
    best = gs.best.solution
    guess = method.guess(best.values)
    others = {c: v for c, v in limits.items() if c != tradeoff}
    nlp = calibrated_limits(others, method.measure(guess), best.measures)
    nlp[tradeoff] = limits[tradeoff]
    return gs, guess, nlp


def _tightest_exact(problem, method: Method, cloud, others, tradeoff, design):
    """The exact tight end (:func:`optimizer.solvers.frontseed.tightest`) from the collocation
    epigraph's ``design`` and the cloud: ``(value, the method's primal start there, the
    other limits calibrated there)`` or ``None``. The tight chain solves with those limits:
    the collocation's reading of the peaks differs more at the stiff tight-end designs
    than at the loose end, where the sweep's limits are calibrated."""
    exact = frontseed.tightest(problem, cloud, others, tradeoff, [design])
    if exact is None:
        return None
    at = method.guess(exact[1])
    limits = calibrated_limits(others, method.measure(at), problem.evaluate(exact[1]))
    return exact[0], at.point, {**limits, tradeoff: exact[0]}


def _seed(problem, cloud, pts, measures, metrics, others, tradeoff, tol, jobs) -> None:
    """Seed every point from the global phase's cloud (:func:`optimizer.solvers.frontseed.improve`:
    SLSQP polishes on the exact simulator, side by side in ``jobs`` processes), then give
    each point the best tighter verified design where that is better
    (:func:`optimizer.solvers.frontseed.carry_tighter`); in place."""
    own = [{**others, tradeoff: p.limit} for p in pts]

    def verified():
        sols = [p.solution() for p in pts]
        return [v.objective_resim if v.ok else None
                for v in verify_batch(problem, sols, own, tol, resim=measures[:len(pts)])]

    executor = Executor(jobs)
    try:
        cands = frontseed.improve(problem, cloud, own, [p.values for p in pts], verified(), tol,
                                  mapper=lambda fn, tasks: executor.map(fn, tasks))
    finally:
        executor.close()
    changed = [k for k, c in enumerate(cands) if c is not None]
    if changed:
        m2, r2 = resimulate(problem, [cands[k].solution.values for k in changed])
        for k, m, row in zip(changed, m2, r2):
            p, sol = pts[k], cands[k].solution
            p.values, p.solver_measures = dict(sol.values), dict(sol.measures)
            p.converged, p.solver_status = True, sol.status
            p.start += f", seeded: SLSQP from a {cands[k].source} design"
            measures[k], metrics[k] = m, row
    for k, j in enumerate(frontseed.carry_tighter(verified())):
        if j is not None:
            p, q = pts[k], pts[j]
            p.values, p.solver_measures = dict(q.values), dict(q.solver_measures)
            p.converged, p.solver_status = True, q.solver_status
            p.start += f", kept point {q.index}'s design"
            measures[k], metrics[k] = dict(measures[j]), dict(metrics[j])


def _keep_candidate(problem, p, cand, measures, metrics, k, own, tol) -> None:
    """Replace point ``p`` (index ``k``) by the global phase's exact-simulator
    candidate when that holds the point's own limits and is better: collocation
    from the candidate can still end in a worse verified optimum (measured on the
    1 s default front: 0.2663 against the candidate's 0.2653, after back-off of a
    tyre-load peak that the grid under-read by 0.46 %)."""
    if not (cand.solution.success and not over(cand.solution.measures, own, tol)):
        return
    if cand.objective >= problem.objective_value(measures[k]) * (1 - 1e-9):
        return
    m, r = resimulate(problem, [cand.solution.values])
    p.values, p.solver_measures = dict(cand.solution.values), dict(cand.solution.measures)
    p.converged, p.solver_status = True, cand.solution.status
    p.start += ", kept the global candidate"
    measures[k], metrics[k] = m[0], r[0]


def _backoff(method: Method, problem, pts, sols, measures, others, tradeoff, tol,
             nlp_limits) -> list[int]:
    """Back off every converged point that exceeds a limit on re-simulation
    (:mod:`optimizer.solvers.backoff`), in place, from the NLP limits it was solved with
    (``nlp_limits[k]`` for point ``k``); the indices of the points changed."""
    changed = []
    for k, p in enumerate(pts):
        own = {**others, tradeoff: p.limit}
        if not p.converged or not over(measures[k], own, tol):
            continue

        def solve(nlp, prev):
            return method.solve(nlp, prev)  # warm: primal and dual

        bo = solve_with_backoff(solve, problem.evaluate, own, tol, first=sols[p.index],
                                first_resim=measures[k], nlp_limits={**nlp_limits[k], tradeoff: p.limit})
        sol = bo.solution
        p.backoff_rounds = bo.rounds
        p.iterations += sum(h["iterations"] for h in bo.history[1:])
        p.converged, p.solver_status = bool(sol.success), sol.status
        p.values, p.solver_measures = dict(sol.values), dict(sol.measures)
        changed.append(k)
    return changed
