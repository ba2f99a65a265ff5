"""The global phase: a cheap search over the bounds before the local solve.

Peak limits make the design landscape rugged: the feasible set can fall apart
into separate windows (peak suspension deflection is not monotone in k2, for
one), and a local solver stays in the window it starts in. The global phase:

1. **Screens** a scrambled Sobol sample of the bounds (``scipy.stats.qmc``'s
   points, computed by :mod:`optimizer.solvers.sobol` without importing scipy.stats;
   fixed seed, so the same inputs give the same result) with one batched
   exact simulation: every design's objective and limits at once.
2. **Ranks** the screened designs: those that meet every limit by objective,
   then the rest by their largest relative excess.
3. **Solves locally** with SLSQP over the exact simulator
   (:class:`optimizer.solvers.shooting.Shooting`) from the nominal design and from the
   best-ranked screened designs that are not close to an earlier start, ``starts``
   solves in all, side by side (:mod:`optimizer.solvers.lockstep`: one batched simulation
   a round, the same results as one after another).
4. Returns the local optima, best first (feasible by objective, then the rest
   by excess): the candidates the collocation solve starts from.

Measured against pymoo's NSGA-II on the default problem (README, Global
phase): SLSQP from each of 16 Sobol starts converged to the same design, a_w
0.30842 m/s² in 8-15 iterations (0.3-0.6 s each), while NSGA-II reached
0.3087-0.3099 in 10,000 evaluations (about 9 s). So the search is multi-start
shooting, not a genetic algorithm.
"""
from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial
from typing import Any

import numpy as np

from ..formulation.problem import DesignProblem
from ..formulation.spec import MAX_STARTS  # noqa: F401  (the cap on starts, checked by spec.global_plan)
from . import lockstep
from .backoff import margins
from .shooting import Shooting, ShootingSolution
from .sobol import scrambled_sobol

#: Local (SLSQP) solves of the default global phase, the nominal start included.
DEFAULT_STARTS = 2
#: Screened Sobol designs per start (rounded up to a power of two).
SCREEN_PER_START = 32
#: Seed of the scrambled Sobol sample.
SEED = 0
#: Two starts closer than this (largest difference of the design scaled by its
#: bound range) are one start.
MIN_DISTANCE = 0.05
#: Relative excess below which a design counts as within its limits when
#: ranking (SLSQP's own constraint tolerance leaves ~1e-12).
FEASIBLE_EXCESS = 1e-6


@dataclass
class Candidate:
    """One local optimum of the global phase, on the exact simulator.

    Attributes
    ----------
    solution : ShootingSolution
        The SLSQP result: ``values`` (SI) and ``measures`` (objective terms
        and constraints, exact).
    start : dict
        The design it started from (SI).
    source : str
        ``nominal``, ``sobol`` or ``start`` (the user's start design: as it is, or
        solved from).
    objective : float
        Its (weighted) objective, exact.
    excess : float
        Its largest relative excess over a limit (<= 0: every limit holds).
    """

    solution: ShootingSolution
    start: dict[str, float]
    source: str
    objective: float
    excess: float

    def describe(self) -> dict[str, Any]:
        """JSON-ready record (SI)."""
        return {"source": self.source, "start": dict(self.start),
                "parameters": dict(self.solution.values), "objective": self.objective,
                "max_excess": self.excess, "converged": self.solution.success,
                "iterations": self.solution.iterations}


@dataclass
class GlobalSearch:
    """Result of :func:`search`.

    Attributes
    ----------
    candidates : list of Candidate
        Local optima, best first.
    screened : int
        Sobol designs simulated in the screen.
    starts : int
        Local solves run.
    simulations : int
        Exact simulations in all (screen and local solves).
    wall_s : float
        Wall time (s).
    """

    candidates: list[Candidate]
    screened: int
    starts: int
    simulations: int
    wall_s: float
    seed: int = SEED
    screen_best: dict[str, Any] = field(default_factory=dict)
    cloud: Cloud | None = None
    #: What the ``infeasible`` hook of :func:`search` returned when no design of the
    #: screen met the limits and it found none either (then no local solve ran).
    infeasibility: Any = None

    @property
    def best(self) -> Candidate:
        """The best candidate."""
        return self.candidates[0]

    def describe(self) -> dict[str, Any]:
        """JSON-ready record of the phase (``solver.global`` in optimum.json)."""
        return {"method": "Sobol screen + multi-start SLSQP on the exact simulator",
                "starts": self.starts, "screened": self.screened, "seed": self.seed,
                "simulations": self.simulations, "wall_s": self.wall_s,
                "candidates": [c.describe() for c in self.candidates]}


def _rank(objective: np.ndarray, excess: np.ndarray) -> np.ndarray:
    """Order: designs within every limit by objective, then the rest by excess."""
    feasible = excess <= FEASIBLE_EXCESS
    return np.lexsort((np.where(feasible, objective, excess), ~feasible))


@dataclass
class Cloud:
    """Screened designs with every measure, from one batched exact simulation.

    Attributes
    ----------
    names : tuple of str
        The design variables (columns of ``designs``).
    designs : numpy.ndarray
        ``(N, len(names))`` designs (SI).
    measures : dict
        Measure name (objective terms and constraints) -> ``(N,)`` exact values
        in the measure's unit.
    """

    names: tuple[str, ...]
    designs: np.ndarray
    measures: dict[str, np.ndarray]

    def objective(self, terms) -> np.ndarray:
        """The (weighted) objective of every design; ``terms`` = [(measure, weight), ...]."""
        return sum(w * self.measures[n] for n, w in terms)

    def excess(self, limits) -> np.ndarray:
        """Every design's largest relative excess over ``limits`` (<= 0: all hold)."""
        if not limits:
            return np.zeros(len(self.designs))
        return np.max([self.measures[c] / lim - 1.0 for c, lim in limits.items()], axis=0)

    def design(self, i: int) -> dict[str, float]:
        """Design ``i`` as {name: value} (SI)."""
        return dict(zip(self.names, map(float, self.designs[i])))

    def ranked(self, terms, limits, count: int, bounds,
               taken: list[np.ndarray] | tuple = ()) -> list[int]:
        """Up to ``count`` designs, best first under ``limits`` (within them by
        objective, then the rest by excess), none closer than :data:`MIN_DISTANCE`
        of the bound range to an earlier one or to a design of ``taken``."""
        lo = np.array([bounds[n][0] for n in self.names])
        span = np.maximum(np.array([bounds[n][1] for n in self.names]) - lo, 1e-300)
        near = [np.asarray(t, float) for t in taken]
        out: list[int] = []
        for i in _rank(self.objective(terms), self.excess(limits)):
            if len(out) >= count:
                break
            x = self.designs[i]
            if all(np.max(np.abs(x - c) / span) >= MIN_DISTANCE for c in near):
                out.append(int(i))
                near.append(x)
        return out


def screen_cloud(problem: DesignProblem, n: int, seed: int = SEED, shooting: Shooting | None = None) -> Cloud:
    """A scrambled Sobol sample of ``problem``'s bounds (``n`` rounded up to a power
    of two), simulated in one exact batch: the objective terms and every limited measure."""
    sh = shooting or Shooting(problem)
    names = problem.design
    lo = np.array([problem.bounds[c][0] for c in names])
    hi = np.array([problem.bounds[c][1] for c in names])
    m = max(1, int(np.ceil(np.log2(max(n, 2)))))
    pts = lo + scrambled_sobol(len(names), m, seed) * (hi - lo)
    if "c_min" in names and "c_max" in names:
        # a sample with c_min > c_max is repaired by swapping the two: the same clipped law
        # (its force range is symmetric in them), named c_min <= c_max
        i, j = names.index("c_min"), names.index("c_max")
        pts[:, [i, j]] = np.sort(pts[:, [i, j]], axis=1)
        pts = np.clip(pts, lo, hi)
    meas = sh._measures(pts / sh.scale)
    return Cloud(tuple(names), pts, {c: meas[:, j] for j, c in enumerate(sh.names)})


def local_solve(problem: DesignProblem, sh: Shooting, start: dict[str, float], source: str) -> Candidate:
    """SLSQP on the exact simulator (``sh``, built for ``problem``) from ``start``."""
    sol = sh.solve(start=start)
    obj = float(sum(w * sol.measures[n] for n, w in problem.objective))
    exc = max((-m for m in margins(sol.measures, problem.limits).values()), default=0.0)
    return Candidate(sol, dict(start), source, obj, exc)


def best_first(cands: list[Candidate]) -> list[Candidate]:
    """``cands`` best first: within every limit by objective, then the rest by excess."""
    order = _rank(np.array([c.objective for c in cands]), np.array([c.excess for c in cands]))
    return [cands[i] for i in order]


def search(problem: DesignProblem, starts: int = DEFAULT_STARTS, screen: int | None = None,
           seed: int = SEED, extra: dict[str, float] | None = None,
           infeasible: Callable[[Cloud], tuple[Any, Candidate] | None] | None = None) -> GlobalSearch:
    """Global phase of ``problem``: Sobol screen, then multi-start SLSQP.

    Parameters
    ----------
    problem : DesignProblem
        The problem; its limits are the true ones.
    starts : int
        Local solves, >= 1: the nominal design and ``starts - 1`` screened ones.
    screen : int, optional
        Sobol designs to screen; default ``SCREEN_PER_START * starts``, rounded
        up to a power of two (0 with a single start: nominal only).
    seed : int
        Seed of the scrambled Sobol sample.
    extra : dict, optional
        One more start (SI), source ``start``: the user's start design
        (``qcar optimize --start`` with ``--global on``), solved besides the others.
    infeasible : callable, optional
        ``infeasible(cloud) -> (record, candidate) or None``, called when neither
        the nominal design nor any screened one meets every limit: a cheap
        search for the tightest values reachable (the driver's). When it
        returns a record, the search ends there, before any local solve, with
        that ``candidate`` (the design it came from) and the record as
        :attr:`GlobalSearch.infeasibility`.

    Returns
    -------
    GlobalSearch
        Candidates best first, and the screened cloud (``None`` without a screen).
    """
    t0 = time.perf_counter()
    sh = Shooting(problem)
    names = problem.design
    lo = np.array([problem.bounds[n][0] for n in names])
    hi = np.array([problem.bounds[n][1] for n in names])
    nominal = np.clip([problem.base[n] for n in names], lo, hi)
    chosen = [(nominal, "nominal")]
    best_screen: dict[str, Any] = {}
    cloud = None
    if starts > 1:
        cloud = screen_cloud(problem, screen if screen is not None else SCREEN_PER_START * starts,
                       seed, sh)
        order = cloud.ranked(problem.objective, problem.limits, 1, problem.bounds)
        i0 = order[0]
        best_screen = {"parameters": cloud.design(i0),
                       "objective": float(cloud.objective(problem.objective)[i0]),
                       "max_excess": float(cloud.excess(problem.limits)[i0])}
        nominal_holds = all(problem.nominal[c] / lim - 1.0 <= FEASIBLE_EXCESS
                            for c, lim in problem.limits.items())
        if (infeasible is not None and not extra and not nominal_holds
                and best_screen["max_excess"] > FEASIBLE_EXCESS):
            # nothing screened meets the limits: ask for the tightest reachable values
            # before the (long) local solves (a user's start is solved, never skipped)
            found = infeasible(cloud)
            if found is not None:
                record, cand = found
                return GlobalSearch(candidates=[cand], screened=len(cloud.designs), starts=0,
                                    simulations=sh.evaluations + cand.solution.evaluations,
                                    wall_s=time.perf_counter() - t0, seed=seed, screen_best=best_screen,
                                    cloud=cloud, infeasibility=record)
        for i in cloud.ranked(problem.objective, problem.limits, starts - 1, problem.bounds, [nominal]):
            chosen.append((cloud.designs[i], "sobol"))
    if extra:
        chosen.append((np.clip([extra.get(n, problem.base[n]) for n in names], lo, hi), "start"))
    # the local solves side by side, one batched simulation a round (the same
    # candidates as one after another: optimizer.solvers.lockstep)
    shs = [Shooting(problem) for _ in chosen]
    cands = lockstep.run([partial(local_solve, problem, s, dict(zip(names, map(float, x))), source)
                          for s, (x, source) in zip(shs, chosen)])
    simulations = sh.evaluations + sum(s.evaluations for s in shs)
    return GlobalSearch(candidates=best_first(cands), screened=0 if cloud is None else len(cloud.designs),
                        starts=len(chosen), simulations=simulations, wall_s=time.perf_counter() - t0,
                        seed=seed, screen_best=best_screen, cloud=cloud)
