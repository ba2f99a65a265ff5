"""The exact front (``qcar pareto --method shooting``): every point solved by SLSQP on
the exact simulator, the solves batched together.

The collocation sweep (:mod:`.sweep`) spends most of its time in IPOPT
iterations of a 40,000-variable NLP, and its designs can use part of the
status rule's 0.1 % on re-simulation. Here every point is a 4-variable SLSQP
problem over the exact simulator with every sample of the peaks constrained
(:class:`optimizer.solvers.shooting.Shooting`), so a converged point holds its limits
exactly (relative excess <= 1e-6, no back-off), and the solves of one round
share one batched simulation (:mod:`optimizer.solvers.lockstep`):

1. **The loose end**: the global phase (:func:`optimizer.solvers.globalsearch.search`)
   with the trade-off relaxed (ten times nominal). Its best candidate is the
   last point, and its value of the trade-off measure is where the limit
   stops being active. The phase's Sobol screen (:data:`SCREEN` designs) is
   the cloud the points start from.
2. **The tight end**: :func:`optimizer.solvers.frontseed.tightest`, the epigraph
   problem on the exact simulator from the loose end's design and the cloud
   design of smallest measure. The first point sits :data:`TIGHT_MARGIN`
   above it.
3. **Every point** is polished from the best cloud design under its own limits
   (:func:`optimizer.solvers.frontseed.starts_for`); all points at once, in lockstep,
   split over ``jobs`` processes.
4. **Neighbours**: a point is polished again from a neighbour's design where
   that design lies in another part of the design space (further than
   :data:`optimizer.solvers.globalsearch.MIN_DISTANCE` of the bound range), for up to
   :data:`NEIGHBOUR_ROUNDS` rounds while that improves a point. A polish
   replaces a point only when it holds the limits and is better.
5. **Carry**: a point worse than a tighter one takes its design
   (:func:`optimizer.solvers.frontseed.carry_tighter`): it holds every looser limit.
6. **Verification** as in the collocation sweep: one batched re-simulation
   with every metric, the status rule against each point's own limits.

Without the global phase (``--global off``) the points start from the nominal
design, and the loose end is SLSQP from it. Given ``--range``, the loose end is
not solved: the points start from the cloud (or the nominal design).

Measured on the default ``susp_defl`` front (README, Pareto fronts): the same
front as polishing the points one by one, in a fraction of the time; no
NSGA-II design at 10,000 evaluations under the same exact limits dominates a
point.
"""
from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from ..execution.executor import Executor, report
from ..formulation.errors import SolverFailure, UsageError
from ..formulation.objectives import CONSTRAINTS
from ..optimization.driver import OPTIMUM_OF, TOLERANCE
from ..solvers import frontseed, globalsearch, lockstep
from ..solvers.globalsearch import FEASIBLE_EXCESS, MIN_DISTANCE, Candidate, best_first, local_solve
from ..solvers.shooting import Shooting
from ..solvers.solution import is_active
from .front import Front, Point, assemble, with_tradeoff
from .settings import DEFAULT_POINTS
from .solves import RELAX_FACTOR, check_binds
from .sweep import TIGHT_MARGIN, default_jobs, resimulate

#: Designs of the global phase's Sobol screen (the cloud the points start from).
SCREEN = frontseed.SCREEN
#: Rounds of polishes from a neighbour's design, at most.
NEIGHBOUR_ROUNDS = 2
#: A polish replaces a point's design only when it is better by more than this (relative).
BETTER = frontseed.BETTER

#: One polish: (problem, the point's limits, start design (SI), where the start came
#: from, the progress label to report when it ends or None).
Task = tuple[Any, Mapping[str, float], Mapping[str, float], str, str | None]


def _solve(task: Task) -> Callable[[], Candidate]:
    prob, limits, start, source, label = task

    def run() -> Candidate:
        own = dataclasses.replace(prob, limits=dict(limits))
        out = local_solve(own, Shooting(own), dict(start), source)
        if label:
            report(label)
        return out

    return run


def polish_group(tasks: Sequence[Task]) -> list[Candidate]:
    """The polishes of one process, in lockstep (:func:`optimizer.solvers.lockstep.run`)."""
    return lockstep.run([_solve(t) for t in tasks])


def polish_all(tasks: Sequence[Task], jobs: int, progress: Callable[[str], None] | None = None
               ) -> list[Candidate]:
    """Every task's candidate, in order: ``jobs`` processes, each running its share
    (every ``jobs``-th task) in lockstep. The candidates do not depend on ``jobs``."""
    if not tasks:
        return []
    jobs = max(1, min(jobs, len(tasks)))
    groups = [list(tasks[i::jobs]) for i in range(jobs)]
    executor = Executor(jobs)
    try:
        done = executor.map(polish_group, groups, progress)
    finally:
        executor.close()
    out: list[Candidate | None] = [None] * len(tasks)
    for g, cands in enumerate(done):
        for j, c in enumerate(cands):
            out[g + j * jobs] = c
    return out  # type: ignore[return-value]


def _held(c: Candidate | None) -> bool:
    return c is not None and c.solution.success and c.excess <= FEASIBLE_EXCESS


def _better(c: Candidate, than: Candidate | None) -> bool:
    """``c`` holds its limits and beats ``than`` (or ``than`` does not hold)."""
    return _held(c) and (not _held(than) or c.objective < than.objective * (1 - BETTER))


def _far(a: Mapping[str, float], b: Mapping[str, float], problem) -> bool:
    """Two designs further apart than :data:`MIN_DISTANCE` of the bound range."""
    return max(abs(a[n] - b[n]) / max(problem.bounds[n][1] - problem.bounds[n][0], 1e-300)
               for n in problem.design) >= MIN_DISTANCE


def _loose_end(problem, tradeoff: str, global_phase: bool, starts: int | None
               ) -> tuple[Candidate, float, globalsearch.GlobalSearch | None, Any]:
    """The relaxed optimum (the loose end), its relaxed limit, the global phase and
    the relaxed problem."""
    relax = RELAX_FACTOR * problem.nominal[tradeoff]
    for attempt in range(3):
        if attempt:
            relax *= RELAX_FACTOR  # still active: relax it further
        relaxed = problem.with_limits({tradeoff: relax})
        if global_phase:
            gs = globalsearch.search(relaxed, globalsearch.DEFAULT_STARTS if starts is None else starts,
                                     screen=SCREEN)
            cands = gs.candidates
        else:
            gs = None
            cands = [local_solve(relaxed, Shooting(relaxed), dict(problem.base), "nominal")]
        cand = _first_held(cands)
        if not _held(cand):
            raise SolverFailure(
                f"cannot find where the {tradeoff} limit stops being active: the optimisation "
                f"without it stopped with '{cand.solution.status}' (largest excess "
                f"{100 * max(cand.excess, 0):.3g}%); check the other limits and --bounds, "
                "or give --range LO:HI")
        if not is_active(cand.solution.measures[tradeoff], relax):
            break
    return cand, relax, gs, relaxed


def _first_held(cands: Sequence[Candidate]) -> Candidate:
    """The best candidate that converged within its limits (else the best of all)."""
    held = [c for c in cands if _held(c)]
    return best_first(held or list(cands))[0]


def compute(problem, tradeoff: str, points: int = DEFAULT_POINTS,
            range_: tuple[float, float] | None = None, progress: Callable[[str], None] | None = None,
            tolerance: float | None = None, jobs: int | None = None, global_phase: bool = True,
            starts: int | None = None) -> Front:
    """The front of ``problem``'s objective against ``tradeoff``, on the exact simulator.

    ``problem`` (record statistic, one scenario; not changed), ``tradeoff``,
    ``points``, ``range_``, ``jobs`` and ``starts`` as :func:`.sweep.compute` takes
    them; ``progress`` is called after each stage and each point's first polish.
    ``tolerance`` is the status rule's (default 0.1 %): the solves themselves hold
    the exact limits. ``global_phase``: screen the bounds (:data:`SCREEN` Sobol
    designs) and start every point from the best screened design under its limits;
    else from the nominal design. The front is the same for any ``jobs``.

    The steps (the module's docstring): :func:`_auto_range` (the loose and the tight
    end) or the cloud of a given range, :func:`_polish_points` (every point from the
    cloud, then from its neighbours, then carried), and the verification of
    :func:`.front.assemble`.

    Raises
    ------
    UsageError
        For a stationary or multi-case problem (the collocation sweep serves those).
    SolverFailure
        When the range cannot be found.
    """
    if problem.statistic != "record" or problem.cases:
        raise UsageError("--method shooting computes fronts of one record; the stationary statistic "
                         "and load cases use --method collocation")
    tol = TOLERANCE if tolerance is None else tolerance
    tick = progress or (lambda _label: None)
    jobs = default_jobs() if jobs is None else jobs
    t_all = time.perf_counter()
    problem = with_tradeoff(problem, tradeoff)
    others = {c: v for c, v in problem.limits.items() if c != tradeoff}
    timing: dict[str, float] = {"build_s": 0.0}
    loose, gs, cloud = None, None, None
    t0 = time.perf_counter()
    if range_ is None:
        lo, hi, info, loose, gs, cloud = _auto_range(problem, tradeoff, others, global_phase, starts, tick)
    else:
        (lo, hi), info = range_, {"source": "user"}
        if global_phase:
            relaxed = problem.with_limits({tradeoff: RELAX_FACTOR * problem.nominal[tradeoff]})
            cloud = globalsearch.screen_cloud(relaxed, SCREEN)
    timing["range_s"] = time.perf_counter() - t0
    grid_limits = [float(v) for v in np.linspace(lo, hi, points)]
    own = [{**others, tradeoff: v} for v in grid_limits]

    t0 = time.perf_counter()
    best, how, rounds = _polish_points(problem, own, cloud, loose, gs, jobs, tick)
    timing["sweep_s"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    measures, metrics = resimulate(problem, [b.solution.values for b in best] + [{}])
    pts = [Point.of(k, grid_limits[k], how[k], b.solution) for k, b in enumerate(best)]
    # SLSQP's constraints a solve: every sample of a peak limit, one per r.m.s. limit
    samples = problem.scenario.steps + 1
    constraints = sum(1 if CONSTRAINTS[c].power else samples for c in problem.limits)
    return assemble(problem, tradeoff, pts, measures, metrics, others, tol, range_=(lo, hi),
                    range_source=info["source"], range_info=info, timing=timing, started=(t0, t_all),
                    optimum=OPTIMUM_OF["shooting"], grid=None, nlp_variables=len(problem.design),
                    nlp_constraints=constraints,
                    global_search=None if gs is None else {k: v for k, v in gs.describe().items()
                                                           if k != "wall_s"},
                    nlp_limits=dict(others), method="shooting",
                    sweep={"neighbour_rounds": rounds,
                           "screened": 0 if cloud is None else len(cloud.designs)})


def _auto_range(problem, tradeoff: str, others: Mapping[str, float], global_phase: bool,
                starts: int | None, tick: Callable[[str], None]):
    """The automatic range: the loose end (the relaxed optimum, :func:`_loose_end`) and
    the tight end (:func:`optimizer.solvers.frontseed.tightest` on the exact simulator).

    Returns ``(lo, hi, range_info, the loose end's candidate, the global phase or None,
    the cloud the points start from or None)``.
    """
    loose, relax, gs, relaxed = _loose_end(problem, tradeoff, global_phase, starts)
    cloud = None if gs is None else gs.cloud
    if global_phase and cloud is None:  # --starts 1: the phase screened nothing
        cloud = globalsearch.screen_cloud(relaxed, SCREEN)
    tick("loose end")
    hi = float(loose.solution.measures[tradeoff])
    extra = [loose.solution.values] + ([] if cloud is not None else [dict(problem.base)])
    tight = frontseed.tightest(problem, cloud, dict(others), tradeoff, extra)
    if tight is None:
        raise SolverFailure(
            f"cannot find the tightest feasible {tradeoff} limit: no start reached a design "
            "within the other limits; they may be infeasible within the bounds: loosen them, "
            "widen --bounds or give --range LO:HI")
    lo_min = tight[0]
    tick("tight end")
    lo = lo_min * (1 + TIGHT_MARGIN)
    check_binds(tradeoff, lo_min, lo, hi)
    info = {"source": "auto", "tightest_feasible": lo_min, "tight_margin": TIGHT_MARGIN,
            "tightest_by": "SLSQP epigraph on the exact simulator", "loosest_active": hi,
            "relaxed_limit": relax,
            "relaxed_solve": {"status": loose.solution.status, "iterations": loose.solution.iterations}}
    return lo, hi, info, loose, gs, cloud


def _polish_points(problem, own: Sequence[Mapping[str, float]], cloud, loose: Candidate | None,
                   gs, jobs: int, tick: Callable[[str], None]) -> tuple[list[Candidate], list[str], int]:
    """Every point's design (steps 3-5 of the module's docstring): polished from the cloud
    (or the nominal design), then from its neighbours' designs, then carried from a
    tighter point where that is better; the loose end's candidate is the last point.

    Returns ``(each point's candidate, how it was found, the neighbour rounds run)``.
    """
    points = len(own)
    best: list[Candidate | None] = [None] * points
    how: list[str] = [""] * points
    solved = list(range(points))
    if loose is not None:  # the relaxed optimum is the loose end point itself
        best[-1], how[-1] = loose, "relaxed, global candidate" if gs is not None else "relaxed"
        solved = solved[:-1]
    tasks: list[Task] = []
    owner: list[int] = []
    for k in solved:
        if cloud is None:
            firsts = [(dict(problem.base), "the nominal design")]
        else:
            firsts = [(d, "a cloud design") for d, _ in frontseed.starts_for(cloud, problem, own[k])]
        for i, (d, src) in enumerate(firsts):
            tasks.append((problem, own[k], d, src, f"point {k}" if i == 0 else None))
            owner.append(k)
    _take(best, how, owner, polish_all(tasks, jobs, tick))
    if loose is not None:
        tick(f"point {points - 1}")
    rounds = _neighbour_rounds(problem, own, best, how, solved, jobs, tick)
    verified = [b.objective if _held(b) else None for b in best]
    for k, j in enumerate(frontseed.carry_tighter(verified)):
        if j is not None:
            best[k], how[k] = best[j], f"{how[k]}, kept point {j}'s design"
    return best, how, rounds  # type: ignore[return-value]


def _neighbour_rounds(problem, own: Sequence[Mapping[str, float]], best: list, how: list[str],
                      solved: Sequence[int], jobs: int, tick: Callable[[str], None]) -> int:
    """Polish each point again from a held neighbour's design in another part of the
    design space, for up to :data:`NEIGHBOUR_ROUNDS` rounds while that changes a point
    (in place); the rounds run."""
    points = len(own)
    rounds = 0
    changed = set(range(points))
    while changed and rounds < NEIGHBOUR_ROUNDS:
        tasks, owner = [], []
        for k in solved:
            for j in (k - 1, k + 1):
                if j in changed and 0 <= j < points and _held(best[j]) and (
                        not _held(best[k]) or _far(best[j].solution.values, best[k].solution.values,
                                                   problem)):
                    tasks.append((problem, own[k], best[j].solution.values, f"point {j}'s design", None))
                    owner.append(k)
        if not tasks:
            break
        rounds += 1
        changed = _take(best, how, owner, polish_all(tasks, jobs, tick))
    return rounds


def _take(best: list, how: list[str], owner: Sequence[int], cands: Sequence[Candidate]) -> set[int]:
    """Keep, per point, the best of its current candidate and ``cands`` (those with
    ``owner[i]`` equal to the point); the points that changed."""
    changed = set()
    by: dict[int, list[Candidate]] = {}
    for k, c in zip(owner, cands):
        by.setdefault(k, []).append(c)
    for k, cs in by.items():
        first, cur = _first_held(cs), best[k]
        if (cur is None or _better(first, cur)
                or not (_held(cur) or _held(first)) and first.excess < cur.excess):
            best[k], how[k] = first, f"SLSQP from {first.source}"
            changed.add(k)
    return changed
