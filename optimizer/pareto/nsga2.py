"""``qcar pareto --method nsga2``: pymoo's NSGA-II on the exact batched simulator, the
front's points read from everything it evaluated.

For users who know genetic algorithms: the same problem, limits, files and status
rules as the other methods, solved the way many of them do it today. NSGA-II
(population :data:`POPULATION`, pymoo's default operators, seed :data:`SEED`) runs
for :data:`EVALUATIONS` designs on two objectives, the objective and the trade-off
measure, with every other limit as a constraint at its exact value. Each
generation is one batched exact simulation, scored by
:class:`optimizer.solvers.shooting.Shooting`'s measures.

The points: the range runs from the smallest trade-off value of any evaluated
design within the other limits to that of the best such design (or ``--range``);
each point is the best evaluated design within its own limits. No local solve
follows, so a point is the best design NSGA-II saw, not an optimum: measured on
the default problem (README, Pareto fronts), the shooting front is better at
every point and takes less time. pymoo is optional (``pip install "qcar[nsga2]"``).
"""
from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..formulation.errors import SolverFailure, UsageError
from ..optimization.driver import TOLERANCE
from ..solvers.shooting import Shooting
from ..solvers.solution import Solution
from .front import Front, Point, assemble, with_tradeoff
from .settings import DEFAULT_POINTS
from .solves import check_binds
from .sweep import TIGHT_MARGIN, resimulate

#: Designs NSGA-II evaluates.
EVALUATIONS = 10_000
#: Its population.
POPULATION = 100
#: Its random seed (fixed: the same inputs give the same front).
SEED = 1


def _pymoo():
    try:
        from pymoo.algorithms.moo.nsga2 import NSGA2
        from pymoo.core.problem import Problem
        from pymoo.optimize import minimize
    except ImportError:
        raise UsageError("--method nsga2 needs pymoo: pip install 'qcar[nsga2]'") from None
    return NSGA2, Problem, minimize


def compute(problem, tradeoff: str, points: int = DEFAULT_POINTS,
            range_: tuple[float, float] | None = None, progress: Callable[[str], None] | None = None,
            tolerance: float | None = None, evaluations: int = EVALUATIONS, seed: int = SEED) -> Front:
    """The front of ``problem``'s objective against ``tradeoff`` from an NSGA-II run.

    ``problem`` (record statistic, one scenario; not changed), ``tradeoff``,
    ``points``, ``range_`` (default: from the evaluated designs) and ``tolerance``
    (the status rule's) as :func:`.sweep.compute` takes them; ``progress`` is called
    as the generations pass (``points + 2`` steps, or ``points`` with a range);
    ``evaluations`` and ``seed`` are NSGA-II's budget and seed.

    The steps: :func:`_run` (NSGA-II, its archive of every evaluated design),
    :func:`_archive_range` (or the given range), :func:`_pick` (each point's best
    archived design within its limits), and the verification of :func:`.front.assemble`.

    Raises
    ------
    UsageError
        Without pymoo, or for a stationary or multi-case problem.
    SolverFailure
        When no evaluated design holds the other limits (with an automatic range).
    """
    if problem.statistic != "record" or problem.cases:
        raise UsageError("--method nsga2 computes fronts of one record; the stationary statistic "
                         "and load cases use --method collocation")
    _pymoo()
    import pymoo

    tol = TOLERANCE if tolerance is None else tolerance
    tick = progress or (lambda _label: None)
    t_all = time.perf_counter()
    problem = with_tradeoff(problem, tradeoff)
    others = {c: v for c, v in problem.limits.items() if c != tradeoff}
    steps = points + (0 if range_ else 2)
    generations = math.ceil(evaluations / POPULATION)
    t0 = time.perf_counter()
    arch = _run(problem, tradeoff, others, evaluations, seed, steps, tick)
    timing = {"build_s": 0.0, "range_s": 0.0, "sweep_s": time.perf_counter() - t0}
    if range_ is None:
        lo, hi, info = _archive_range(arch, tradeoff, others)
    else:
        (lo, hi), info = range_, {"source": "user"}
    grid_limits = [float(v) for v in np.linspace(lo, hi, points)]
    picks, found = _pick(arch, grid_limits)
    designs = [{n: float(arch.x[i, k]) for k, n in enumerate(problem.design)} for i in picks]
    t0 = time.perf_counter()
    measures, metrics = resimulate(problem, designs + [{}])
    n_eval = len(arch.x)
    pts = [Point.of(k, grid_limits[k], "NSGA-II archive", Solution(
        success=ok, status=(f"the best of {n_eval} evaluated designs within these limits" if ok
                            else f"none of {n_eval} evaluated designs holds these limits"),
        values=d, measures=dict(zip(arch.names, arch.m[picks[k]].tolist())), objective=math.nan,
        iterations=generations, wall_s=0.0)) for k, (d, ok) in enumerate(zip(designs, found))]
    # not a local optimum: the archive's best within the limits, said so; a point without one
    # is infeasible by the archive, whatever its nearest design's re-simulation
    none_found = {k: (f"none of the {n_eval} designs NSGA-II evaluated holds these limits; loosen "
                      "them or widen --bounds") for k, ok in enumerate(found) if not ok}
    return assemble(problem, tradeoff, pts, measures, metrics, others, tol, range_=(lo, hi),
                    range_source=info["source"], range_info=info, timing=timing, started=(t0, t_all),
                    optimum="NSGA-II",
                    found=(f"the best of the {n_eval} designs NSGA-II evaluated within these limits "
                           "(not a local optimum)"), none_found=none_found,
                    grid=None, nlp_variables=len(problem.design), nlp_constraints=len(others),
                    nlp_limits=dict(others), method="nsga2",
                    sweep={"evaluations": int(n_eval), "population": POPULATION, "generations": generations,
                           "seed": int(seed), "within_limits": int(arch.feasible.sum()),
                           "pymoo": pymoo.__version__})


@dataclass
class Archive:
    """Every design NSGA-II evaluated: the designs ``x`` (SI, one a row), their exact
    measures ``m`` (columns ``names``), objective ``obj``, largest relative excess over
    the other limits ``excess``, and whether they hold them (``feasible``)."""

    x: np.ndarray
    m: np.ndarray
    names: list[str]
    obj: np.ndarray
    excess: np.ndarray
    feasible: np.ndarray
    j_trade: int


def _run(problem, tradeoff: str, others: dict[str, float], evaluations: int, seed: int, steps: int,
         tick: Callable[[str], None]) -> Archive:
    """NSGA-II on (objective, trade-off measure) with the other limits as constraints, every
    generation one batched exact simulation (:meth:`optimizer.solvers.shooting.Shooting.measures_of`);
    ``tick`` is called ``steps`` times as the generations pass. Returns its archive."""
    NSGA2, Problem, minimize = _pymoo()
    sh = Shooting(problem)
    names = list(sh.names)
    terms = [(names.index(n), w) for n, w in problem.objective]
    j_trade = names.index(tradeoff)
    j_other = [(names.index(c), lim) for c, lim in others.items()]
    lo_b = np.array([problem.bounds[n][0] for n in problem.design])
    hi_b = np.array([problem.bounds[n][1] for n in problem.design])
    seen_x: list[np.ndarray] = []
    seen_m: list[np.ndarray] = []
    generations = math.ceil(evaluations / POPULATION)
    done = [0, 0]

    class Car(Problem):
        def __init__(self):
            super().__init__(n_var=len(lo_b), n_obj=2, n_ieq_constr=len(j_other), xl=lo_b, xu=hi_b)

        def _evaluate(self, x, out, *args, **kwargs):
            m = sh.measures_of(x)
            seen_x.append(np.array(x, float))
            seen_m.append(m)
            obj = sum(w * m[:, j] for j, w in terms)
            out["F"] = np.column_stack([obj, m[:, j_trade]])
            out["G"] = np.column_stack([m[:, j] / lim - 1.0 for j, lim in j_other]) if j_other else \
                np.zeros((len(x), 0))
            done[0] += 1
            while done[1] < steps * done[0] // max(generations, 1) and done[1] < steps:
                done[1] += 1
                tick(f"generation {done[0]}")

    minimize(Car(), NSGA2(pop_size=POPULATION), ("n_eval", int(evaluations)), seed=int(seed), verbose=False)
    while done[1] < steps:
        done[1] += 1
        tick("NSGA-II done")
    x, m = np.vstack(seen_x), np.vstack(seen_m)
    obj = sum(w * m[:, j] for j, w in terms)
    excess = np.max(np.column_stack([m[:, j] / lim - 1.0 for j, lim in j_other]), axis=1) if j_other \
        else np.zeros(len(x))
    return Archive(x, m, names, obj, excess, excess <= 0.0, j_trade)


def _archive_range(arch: Archive, tradeoff: str, others: dict[str, float]):
    """The automatic range from the archive: from the smallest trade-off value of a design
    within the other limits to that of the best such design; ``(lo, hi, range_info)``."""
    feasible, m, j_trade = arch.feasible, arch.m, arch.j_trade
    if not feasible.any():
        raise SolverFailure(f"no design NSGA-II evaluated holds the limits on {', '.join(others)}; "
                            "loosen them, widen --bounds or give --range LO:HI")
    i_best = int(np.flatnonzero(feasible)[np.argmin(arch.obj[feasible])])
    lo = float(m[feasible, j_trade].min())
    hi = float(m[i_best, j_trade])
    # the same rule as the other methods: the first point would sit TIGHT_MARGIN above lo
    check_binds(tradeoff, lo, lo * (1 + TIGHT_MARGIN), hi)
    info = {"source": "auto", "tightest_feasible": lo, "tight_margin": 0.0,
            "tightest_by": "the smallest value among the designs NSGA-II evaluated within the other "
                           "limits", "loosest_active": hi}
    return lo, hi, info


def _pick(arch: Archive, grid_limits: list[float]) -> tuple[list[int], list[bool]]:
    """Each point's archived design: the best within its limits (found), else the one nearest
    to them (to report how far off it is); ``(indices, found)``."""
    picks, found = [], []
    for lim in grid_limits:
        ok = arch.feasible & (arch.m[:, arch.j_trade] <= lim)
        if ok.any():
            picks.append(int(np.flatnonzero(ok)[np.argmin(arch.obj[ok])]))
            found.append(True)
        else:
            worst = np.maximum(arch.excess, arch.m[:, arch.j_trade] / lim - 1.0)
            picks.append(int(np.argmin(worst)))
            found.append(False)
    return picks, found
