"""The global phase: a cheap search over the bounds before the local solve.

Peak limits make the design landscape rugged: the feasible set can fall apart
into separate windows (peak suspension deflection is not monotone in k2, for
one), and a local solver stays in the window it starts in. The global phase:

1. **Screens** a scrambled Sobol sample of the bounds (``scipy.stats.qmc``,
   fixed seed, so the same inputs give the same result) with one batched
   exact simulation: every design's objective and limits at once.
2. **Ranks** the screened designs: those that meet every limit by objective,
   then the rest by their largest relative excess.
3. **Solves locally** with SLSQP over the exact simulator
   (:class:`optimizer.shooting.Shooting`) from the nominal design and from the
   best-ranked screened designs that are not close to an earlier start, ``starts``
   solves in all.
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
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.stats import qmc

from .backoff import margins
from .problem import DesignProblem
from .shooting import Shooting, ShootingSolution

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
        ``nominal`` or ``sobol``.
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


def search(problem: DesignProblem, starts: int = DEFAULT_STARTS, screen: int | None = None,
           seed: int = SEED) -> GlobalSearch:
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

    Returns
    -------
    GlobalSearch
        Candidates best first.
    """
    t0 = time.perf_counter()
    sh = Shooting(problem)
    names = problem.design
    lo = np.array([problem.bounds[n][0] for n in names])
    hi = np.array([problem.bounds[n][1] for n in names])
    nominal = np.clip([problem.base[n] for n in names], lo, hi)
    chosen = [(nominal, "nominal")]
    n_screen = 0
    best_screen: dict[str, Any] = {}
    if starts > 1:
        n_screen = screen if screen is not None else SCREEN_PER_START * starts
        m = max(1, int(np.ceil(np.log2(max(n_screen, 2)))))
        pts = lo + qmc.Sobol(len(names), scramble=True, seed=seed).random_base2(m) * (hi - lo)
        n_screen = pts.shape[0]
        meas = sh._measures(pts / sh.scale)
        col = {n: j for j, n in enumerate(sh.names)}
        f = sum(w * meas[:, col[n]] for n, w in problem.objective)
        excess = np.max([meas[:, col[c]] / lim - 1.0 for c, lim in problem.limits.items()], axis=0) \
            if problem.limits else np.zeros(n_screen)
        order = _rank(f, excess)
        i0 = int(order[0])
        best_screen = {"parameters": dict(zip(names, pts[i0].tolist())), "objective": float(f[i0]),
                       "max_excess": float(excess[i0])}
        for i in order:
            if len(chosen) >= starts:
                break
            if all(np.max(np.abs(pts[i] - c) / (hi - lo)) >= MIN_DISTANCE for c, _ in chosen):
                chosen.append((pts[i], "sobol"))
    cands = []
    for x, source in chosen:
        start = dict(zip(names, map(float, x)))
        sol = sh.solve(start=start)
        obj = float(sum(w * sol.measures[n] for n, w in problem.objective))
        exc = max((-m for m in margins(sol.measures, problem.limits).values()), default=0.0)
        cands.append(Candidate(sol, start, source, obj, exc))
    order = _rank(np.array([c.objective for c in cands]), np.array([c.excess for c in cands]))
    return GlobalSearch(candidates=[cands[i] for i in order], screened=n_screen, starts=len(chosen),
                        simulations=sh.evaluations, wall_s=time.perf_counter() - t0, seed=seed,
                        screen_best=best_screen)
