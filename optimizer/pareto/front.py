"""Result types of a sweep: its points and the front, and the dominance rule."""
from __future__ import annotations

import math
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

    @property
    def ok(self) -> bool:
        """True for a verified point (status ``optimal``)."""
        return self.status == "optimal"

    def solution(self) -> Solution:
        """The point's design as its solver left it, to verify (:func:`optimizer.driver.verify_batch`)."""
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


def judge(points: list[Point], verified: list) -> None:
    """Give each point its verification (a :class:`optimizer.driver.VerifiedResult`: the
    exact measures and metrics, objective, margins, status and message), in place."""
    for p, v in zip(points, verified):
        p.resim, p.metrics, p.objective, p.margins = v.resim, v.metrics, v.objective_resim, v.margins
        p.status, p.message = v.status, v.message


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
