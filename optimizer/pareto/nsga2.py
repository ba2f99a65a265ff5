"""``qcar pareto --method nsga2``: pymoo's NSGA-II on the exact batched simulator, the
front's points read from everything it evaluated.

For users who know genetic algorithms: the same problem, limits, files and status
rules as the other methods, solved the way many of them do it today. NSGA-II
(population :data:`POPULATION`, pymoo's default operators, seed :data:`SEED`) runs
for :data:`EVALUATIONS` designs on two objectives, the objective and the trade-off
measure, with every other limit as a constraint at its exact value. Each
generation is one batched exact simulation, scored by
:class:`optimizer.shooting.Shooting`'s measures.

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

import numpy as np

from ..formulation.errors import SolverFailure, UsageError
from ..optimization.driver import TOLERANCE, verify_batch
from ..solvers.shooting import Shooting
from .front import Front, Point, flag_dominated, judge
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
    NSGA2, Problem, minimize = _pymoo()
    import pymoo

    tol = TOLERANCE if tolerance is None else tolerance
    tick = progress or (lambda _label: None)
    t_all = time.perf_counter()
    problem = problem.with_limits({tradeoff: problem.limits.get(tradeoff, problem.nominal[tradeoff])},
                                  {tradeoff: "sweep"})
    others = {c: v for c, v in problem.limits.items() if c != tradeoff}
    sh = Shooting(problem)
    names = list(sh.names)
    terms = [(names.index(n), w) for n, w in problem.objective]
    j_trade = names.index(tradeoff)
    j_other = [(names.index(c), lim) for c, lim in others.items()]
    lo_b = np.array([problem.bounds[n][0] for n in problem.design])
    hi_b = np.array([problem.bounds[n][1] for n in problem.design])
    seen_x: list[np.ndarray] = []
    seen_m: list[np.ndarray] = []
    steps = points + (0 if range_ else 2)
    generations = math.ceil(evaluations / POPULATION)
    done = [0, 0]

    class Car(Problem):
        def __init__(self):
            super().__init__(n_var=len(lo_b), n_obj=2, n_ieq_constr=len(j_other), xl=lo_b, xu=hi_b)

        def _evaluate(self, x, out, *args, **kwargs):
            m = sh._measures(x / sh.scale)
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

    t0 = time.perf_counter()
    minimize(Car(), NSGA2(pop_size=POPULATION), ("n_eval", int(evaluations)), seed=int(seed), verbose=False)
    while done[1] < steps:
        done[1] += 1
        tick("NSGA-II done")
    x, m = np.vstack(seen_x), np.vstack(seen_m)
    obj = sum(w * m[:, j] for j, w in terms)
    excess = np.max(np.column_stack([m[:, j] / lim - 1.0 for j, lim in j_other]), axis=1) if j_other \
        else np.zeros(len(x))
    feasible = excess <= 0.0
    timing = {"build_s": 0.0, "range_s": 0.0, "sweep_s": time.perf_counter() - t0}
    if range_ is None:
        if not feasible.any():
            raise SolverFailure(f"no design NSGA-II evaluated holds the limits on {', '.join(others)}; "
                                "loosen them, widen --bounds or give --range LO:HI")
        i_best = int(np.flatnonzero(feasible)[np.argmin(obj[feasible])])
        lo = float(m[feasible, j_trade].min())
        hi = float(m[i_best, j_trade])
        # the same rule as the other methods: the first point would sit TIGHT_MARGIN above lo
        check_binds(tradeoff, lo, lo * (1 + TIGHT_MARGIN), hi)
        source = "auto"
        info = {"source": "auto", "tightest_feasible": lo, "tight_margin": 0.0,
                "tightest_by": "the smallest value among the designs NSGA-II evaluated within the other "
                               "limits", "loosest_active": hi}
    else:
        lo, hi = range_
        source, info = "user", {"source": "user"}
    grid_limits = [float(v) for v in np.linspace(lo, hi, points)]
    picks, found = [], []
    for lim in grid_limits:
        ok = feasible & (m[:, j_trade] <= lim)
        if ok.any():
            picks.append(int(np.flatnonzero(ok)[np.argmin(obj[ok])]))
            found.append(True)
        else:  # the design nearest to these limits, to report how far off it is
            worst = np.maximum(excess, m[:, j_trade] / lim - 1.0)
            picks.append(int(np.argmin(worst)))
            found.append(False)
    designs = [{n: float(x[i, k]) for k, n in enumerate(problem.design)} for i in picks]
    t0 = time.perf_counter()
    measures, metrics = resimulate(problem, designs + [{}])
    n_ok = int(feasible.sum())
    pts = [Point(index=k, limit=grid_limits[k], start="NSGA-II archive", converged=ok,
                 solver_status=(f"the best of {len(x)} evaluated designs within these limits" if ok
                                else f"none of {len(x)} evaluated designs holds these limits"),
                 iterations=generations, wall_s=0.0, values=d,
                 solver_measures=dict(zip(names, m[picks[k]].tolist())))
           for k, (d, ok) in enumerate(zip(designs, found))]
    judge(pts, verify_batch(problem, [p.solution() for p in pts],
                            [{**others, tradeoff: lim} for lim in grid_limits], tol,
                            resim=measures[:-1], metrics=metrics[:-1]))
    for p, ok in zip(pts, found):
        # not a local optimum: the archive's best within the limits, said so
        if ok and p.status == "optimal":
            p.message = (f"the best of the {len(x)} designs NSGA-II evaluated within these limits "
                         "(not a local optimum); the re-simulated design meets every limit")
        elif not ok:
            p.status, p.message = "infeasible", (f"none of the {len(x)} designs NSGA-II evaluated "
                                                 "holds these limits; loosen them or widen --bounds")
    flag_dominated(pts, tradeoff)
    timing["resim_s"] = time.perf_counter() - t0
    timing["total_s"] = time.perf_counter() - t_all
    return Front(problem=problem, tradeoff=tradeoff, points=pts, range=(float(lo), float(hi)),
                 range_source=source, limits=others, range_info=info, nominal_metrics=metrics[-1],
                 nominal_objective=problem.objective_value(measures[-1]), grid=None,
                 nlp_variables=len(problem.design), nlp_constraints=len(j_other), timing=timing,
                 nominal_resim=measures[-1], nlp_limits=dict(others), method="nsga2",
                 sweep={"evaluations": int(len(x)), "population": POPULATION, "generations": generations,
                        "seed": int(seed), "within_limits": n_ok, "pymoo": pymoo.__version__})
