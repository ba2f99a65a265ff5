"""Solve and verify a problem over load cases (``[[scenarios]]``).

One NLP holds every case with the design shared: for the stationary
statistic one Lyapunov block per case (:class:`optimizer.solvers.lyapunov.LyapunovNLP`).
Each case is then verified exactly as a single-scenario run (the numpy
Lyapunov values and one long simulation), and the status rules of
:mod:`optimizer.optimization.driver` apply to every constraint of every case at once.
The worst case is the one with the largest optimal objective (for
``aggregate = "max"``, the case that sets it); the console table, the CSVs
and the plots show it.
"""
from __future__ import annotations

import time
from typing import Any

from ..formulation.scenarios import aggregate_values
from ..solvers.solution import is_active
from .result import OptimizationRun
from .status import OPTIMUM_OF, long_checks, verdict


def _flat(problem, per_case: list[dict[str, float]]) -> dict[str, float]:
    """``"constraint [case]" -> value`` over every case (names for status messages)."""
    return {f"{c} [{lc.name}]": m[c] for lc, m in zip(problem.cases, per_case) for c in lc.problem.limits}


def optimize_cases(problem, method: str, tolerance: float, grid=None) -> OptimizationRun:
    """Solve ``problem`` (with ``problem.cases``) and verify every case.

    The status is :func:`optimizer.optimization.status.verdict`'s, the rule of every
    verified design, here over every constraint of every case at once.
    ``grid`` is the collocation grid of a record problem.
    Returns an :class:`OptimizationRun` whose ``problem`` is the worst case's
    single-scenario problem and whose ``cases`` holds every case's
    nominal, solver and verified values.
    """
    from ..formulation.objectives import objective_value

    t0 = time.perf_counter()
    cases = problem.cases
    weights = [lc.weight for lc in cases]
    record: dict[str, Any] = {}  # the result's record fields
    from ..formulation.statistic import stationary_road

    if problem.statistic == "stationary":
        from ..solvers.lyapunov import Case, LyapunovNLP

        nlp = LyapunovNLP(problem, [Case(lc.name, dict(lc.problem.base),
                                         stationary_road(lc.problem.scenario).road_class,
                                         lc.problem.scenario.speed, lc.weight, dict(lc.problem.limits))
                                    for lc in cases], problem.aggregate)
        sol = nlp.solve(problem.limits)
        method = "lyapunov"
    else:
        from ..solvers.multirecord import RecordCases

        nlp = RecordCases(problem, grid)
        sol = nlp.solve()
        method = "collocation"
        g = nlp.grid
        record["grid"] = {"intervals_per_s": g.intervals_per_s, "degree": g.degree, "scheme": "radau",
                         "intervals": [tr.k for tr in nlp.trs],
                         "lead_in_intervals": [tr.k_lead for tr in nlp.trs]}
    record.update(nlp_constraints=nlp.nlp_constraints, solve_s=sol.wall_s, transcription=nlp)
    solver_cases = nlp.case_measures(sol.w)
    resim_cases = [lc.problem.evaluate(sol.values) for lc in cases]
    f_opt = [objective_value(lc.problem.objective, m) for lc, m in zip(cases, resim_cases)]
    f_nom = [objective_value(lc.problem.objective, lc.problem.nominal) for lc in cases]
    obj_resim = aggregate_values(f_opt, weights, problem.aggregate)
    obj_nom = aggregate_values(f_nom, weights, problem.aggregate)
    limits = {f"{c} [{lc.name}]": v for lc in cases for c, v in lc.problem.limits.items()}
    # each case's long simulation (stationary), its nominal design and the optimum in one batch
    checks = ([long_checks(lc.problem, [sol.values])[0] for lc in cases]
              if problem.statistic == "stationary" else [None] * len(cases))
    status, msg = verdict(sol, _flat(problem, resim_cases), limits, tolerance, OPTIMUM_OF[method],
                          objective=obj_resim, nominal=_flat(problem, [lc.problem.nominal for lc in cases]),
                          nominal_objective=obj_nom, checks=list(zip((lc.name for lc in cases), checks)))
    worst = max(range(len(cases)), key=lambda i: f_opt[i])
    wp = cases[worst].problem
    record["worst_case"] = cases[worst].name
    record["cases"] = [{
        "name": lc.name, "weight": lc.weight, "parameters": dict(lc.overrides),
        "scenario": lc.problem.scenario.to_dict(),
        "objective": {"nominal": f_nom[i], "optimal": f_opt[i],
                      "improvement_pct": 100.0 * (1.0 - f_opt[i] / f_nom[i]) if f_nom[i] else None},
        "constraints": [{"name": c, "limit": lim, "limit_source": lc.problem.limit_source[c],
                         "nominal": lc.problem.nominal[c], "optimal": resim_cases[i][c],
                         "solver": solver_cases[i].get(c),
                         "ok": resim_cases[i][c] <= lim * (1 + tolerance)}
                        for c, lim in lc.problem.limits.items()],
        "measures": {"nominal": dict(lc.problem.nominal), "optimal": dict(resim_cases[i])},
        **({"simulation_check": checks[i]} if problem.statistic == "stationary" else {}),
    } for i, lc in enumerate(cases)]
    if problem.statistic == "stationary":
        record["simulation_check"] = checks[worst]
    record["aggregate"] = {"how": problem.aggregate, "nominal": obj_nom, "optimal": obj_resim}
    solver_w = {n: solver_cases[worst][n] for n in wp.measures if n in solver_cases[worst]}
    active = {c: is_active(solver_w.get(c, resim_cases[worst][c]), lim) for c, lim in wp.limits.items()}
    return OptimizationRun(
        problem=wp, solution=sol, status=status, message=msg, resim=resim_cases[worst],
        solver_values=solver_w, objective_resim=obj_resim, active=active,
        simulation=wp.simulate(sol.values), tolerance=tolerance, method=method,
        wall_s=time.perf_counter() - t0, build_s=nlp.build_s, nlp_variables=int(nlp.nlp_variables),
        **record)
