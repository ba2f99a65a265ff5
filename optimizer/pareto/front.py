"""Result types of a sweep: its points and the front, and the dominance rule."""
from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from ..solvers.solution import Solution

#: Relative difference below which two points are equal in a coordinate.
DOMINANCE_RTOL = 1e-6


@dataclass
class Point:
    """One point of the front."""

    index: int
    limit: float
    start: str                       # "epigraph", "warm", "cold", "relaxed", "warm, cold restart"
    converged: bool
    solver_status: str
    iterations: int
    wall_s: float
    values: dict[str, float]         # design parameters (SI)
    solver_measures: dict[str, float]
    resim: dict[str, float] = field(default_factory=dict)
    metrics: dict[str, float] = field(default_factory=dict)
    objective: float = math.nan      # re-simulated
    status: str = ""
    message: str = ""
    dominated: bool | None = None
    backoff_rounds: int = 0
    margins: dict[str, float] = field(default_factory=dict)

    @classmethod
    def of(cls, index: int, limit: float, start: str, solution: Solution) -> Point:
        """The point ``index`` at trade-off ``limit``: what its method returned, not yet verified."""
        return cls(index=index, limit=limit, start=start, converged=bool(solution.success),
                   solver_status=solution.status, iterations=int(solution.iterations),
                   wall_s=float(solution.wall_s), values=dict(solution.values),
                   solver_measures=dict(solution.measures))

    @property
    def ok(self) -> bool:
        """True for a verified point (status ``optimal``)."""
        return self.status == "optimal"

    def solution(self) -> Solution:
        """The point's design as its solver left it, to verify
        (:func:`optimizer.optimization.driver.verify_batch`)."""
        return Solution(success=self.converged, status=self.solver_status, values=dict(self.values),
                        measures=dict(self.solver_measures), objective=math.nan,
                        iterations=self.iterations, wall_s=self.wall_s)


@dataclass
class Front:
    """A computed front and everything ``pareto.json`` records."""

    problem: Any
    tradeoff: str
    points: list[Point]
    range: tuple[float, float]
    range_source: str
    limits: dict[str, float]                 # the other constraints' limits used
    range_info: dict[str, Any]
    nominal_metrics: dict[str, float]
    nominal_objective: float
    grid: dict[str, Any] | None
    nlp_variables: int
    nlp_constraints: int
    timing: dict[str, float]
    global_search: dict[str, Any] | None = None   # the global phase (no wall time)
    nlp_limits: dict[str, float] = field(default_factory=dict)  # the other limits as the NLP saw them
    nominal_resim: dict[str, float] = field(default_factory=dict)
    simulation_check: dict[str, Any] | None = None
    method: str = "collocation"                   # collocation, lyapunov or shooting (the solves)
    sweep: dict[str, Any] = field(default_factory=dict)  # what the method's sweep did (shooting)

    @property
    def nominal_tradeoff(self) -> float:
        """The nominal design's trade-off measure: its record metric, or its
        stationary value (K sigma or sigma) under the stationary statistic."""
        from ..formulation.objectives import CONSTRAINTS

        if self.problem.statistic == "stationary":
            return self.nominal_resim[self.tradeoff]
        return self.nominal_metrics[CONSTRAINTS[self.tradeoff].metric]

    @property
    def front(self) -> list[Point]:
        """The verified, non-dominated points, by increasing limit."""
        return [p for p in self.points if p.ok and not p.dominated]


def with_tradeoff(problem, tradeoff: str):
    """The front's problem: ``problem`` (not changed) with the trade-off limit, by default
    the nominal design's own value, its source ``sweep``."""
    return problem.with_limits({tradeoff: problem.limits.get(tradeoff, problem.nominal[tradeoff])},
                               {tradeoff: "sweep"})


def judge(points: list[Point], verified: list) -> None:
    """Give each point its verification (a :class:`optimizer.optimization.driver.VerifiedResult`: the
    exact measures and metrics, objective, margins, status and message), in place."""
    for p, v in zip(points, verified):
        p.resim, p.metrics, p.objective, p.margins = v.resim, v.metrics, v.objective_resim, v.margins
        p.status, p.message = v.status, v.message


def assemble(problem, tradeoff: str, points: list[Point], measures: Sequence[Mapping[str, float]],
             metrics: Sequence[Mapping[str, float]], others: Mapping[str, float], tolerance: float, *,
             range_: tuple[float, float], range_source: str, range_info: dict[str, Any],
             timing: dict[str, float], started: tuple[float, float], optimum: str = "collocation",
             found: str = "converged", none_found: Mapping[int, str] | None = None,
             **fields: Any) -> Front:
    """The front of every method: its points verified, judged and flagged, and the :class:`Front`.

    Parameters
    ----------
    problem : DesignProblem
        The problem with the trade-off limit (the front's).
    tradeoff : str
        The swept constraint.
    points : list of Point
        Every point as its method left it (:meth:`Point.of`), by increasing limit.
    measures, metrics : sequence of dict
        The exact measures and metrics rows of every point, then of the nominal design
        (last), from the method's own batched re-simulation.
    others : dict
        The other constraints' limits; each point is held to them and its own limit.
    tolerance : float
        The status rule's.
    range_, range_source, range_info
        The range of limits and how it was found (``pareto.json``).
    timing : dict
        The method's wall times; ``resim_s`` and ``total_s`` are added here, from
        ``started`` (the verification's and the whole front's start, ``perf_counter``).
    optimum, found : str
        What found the points and how (:func:`optimizer.optimization.status.classify`).
    none_found : dict, optional
        Points for which the method found no design within their limits (NSGA-II's
        archive): index -> why; they are ``infeasible`` whatever their nearest design's
        re-simulation says.
    **fields
        The rest of :class:`Front` (grid, NLP size, global phase, method, sweep).

    Under the stationary statistic every point is also checked by one long simulation
    (:func:`optimizer.optimization.status.long_checks`), recorded as the front's
    ``simulation_check``.
    """
    from ..optimization.driver import verify_batch

    n = len(points)
    own = [{**others, tradeoff: p.limit} for p in points]
    verified = verify_batch(problem, [p.solution() for p in points], own, tolerance, resim=measures[:n],
                            metrics=metrics[:n], optimum=optimum, found=found, long_check=True)
    judge(points, verified)
    for k, why in (none_found or {}).items():
        points[k].status, points[k].message = "infeasible", why
    flag_dominated(points, tradeoff)
    checks = [v.simulation_check for v in verified]
    check = None
    if checks and checks[0] is not None:  # the batch as one record: every point, then the nominal
        check = {**checks[0], "ok": all(c["ok"] for c in checks),
                 "designs": [c["designs"][1] for c in checks] + [checks[0]["designs"][0]]}
    t_resim, t_all = started
    timing["resim_s"] = time.perf_counter() - t_resim
    timing["total_s"] = time.perf_counter() - t_all
    lo, hi = range_
    return Front(problem=problem, tradeoff=tradeoff, points=points, range=(float(lo), float(hi)),
                 range_source=range_source, limits=dict(others), range_info=range_info,
                 nominal_metrics=metrics[n], nominal_objective=problem.objective_value(measures[n]),
                 timing=timing, nominal_resim=measures[n], simulation_check=check, **fields)


def mark_dominated(xs: list[float], ys: list[float], ok: list[bool],
                   rtol: float = DOMINANCE_RTOL) -> list[bool | None]:
    """For each point, whether another verified point is at least as good in both
    coordinates and better (beyond ``rtol``) in one; ``None`` for unverified points."""
    out: list[bool | None] = []
    for i in range(len(xs)):
        if not ok[i]:
            out.append(None)
            continue
        dom = False
        for j in range(len(xs)):
            if j == i or not ok[j]:
                continue
            le = xs[j] <= xs[i] * (1 + rtol) and ys[j] <= ys[i] * (1 + rtol)
            lt = xs[j] < xs[i] * (1 - rtol) or ys[j] < ys[i] * (1 - rtol)
            if le and lt:
                dom = True
                break
        out.append(dom)
    return out


def flag_dominated(points: list[Point], tradeoff: str) -> None:
    """Set every point's ``dominated`` flag (:func:`mark_dominated` on the re-simulated
    trade-off measure and objective), in place."""
    flags = mark_dominated([p.resim[tradeoff] for p in points], [p.objective for p in points],
                           [p.ok for p in points])
    for p, f in zip(points, flags):
        p.dominated = f


def front_status(front: Front) -> str:
    """``complete`` (every point verified), ``partial`` (some), else ``infeasible``
    (every point infeasible) or ``failed``: a front without a verified point never
    reads like a result."""
    st = [p.status for p in front.points]
    if all(x == "optimal" for x in st):
        return "complete"
    if "optimal" in st:
        return "partial"
    return "infeasible" if all(x == "infeasible" for x in st) else "failed"
