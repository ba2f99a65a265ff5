"""Which method computes a front, and the one entry point for every front.

* ``shooting`` (the default for one record): every point by SLSQP on the exact
  simulator, the solves batched together (:mod:`.exact`). Its points hold their
  limits exactly, and it is the fastest (README, Pareto fronts).
* ``collocation``: one collocation NLP, two warm-started chains of IPOPT solves,
  back-off and seeding (:mod:`.sweep`); the default for load cases.
* ``nsga2``: pymoo's NSGA-II on the exact batched simulator, each point the best
  design it evaluated within the point's limits (:mod:`.nsga2`); a familiar
  alternative, slower and worse than ``shooting`` on the default problem.
* ``lyapunov``: the stationary statistic's NLP in the same chains (always, for
  ``--statistic stationary``).
"""
from __future__ import annotations

from collections.abc import Callable

from ..formulation.errors import UsageError
from .front import Front
from .settings import DEFAULT_POINTS, FRONT_METHODS, choose_method

__all__ = ["FRONT_METHODS", "compute_front", "front_method"]


def front_method(requested: str | None, problem, grid_given: bool = False) -> str:
    """The method that computes ``problem``'s front: ``shooting``, ``collocation`` or ``lyapunov``.

    Parameters
    ----------
    requested : str or None
        What the user asked for (None: the default).
    problem : DesignProblem
        The resolved problem.
    grid_given : bool
        The user set the collocation grid (``--grid-rate``, ``--degree``): without
        a ``requested`` method, that means collocation.

    Raises
    ------
    UsageError
        An unknown method, or one that cannot solve the problem.
    """
    requested = choose_method(requested, problem.statistic, bool(problem.cases), grid_given)
    if requested == "nsga2":
        from importlib.util import find_spec

        try:
            missing = find_spec("pymoo") is None
        except (ImportError, ValueError):  # a broken or blocked install
            missing = True
        if missing:  # before any work or output folder
            raise UsageError("--method nsga2 needs pymoo: pip install 'qcar[nsga2]'")
    return requested


def compute_front(problem, tradeoff: str, points: int = DEFAULT_POINTS,
                  range_: tuple[float, float] | None = None, method: str | None = None, grid=None,
                  progress: Callable[[str], None] | None = None, tolerance: float | None = None,
                  jobs: int | None = None, global_phase: bool = True, starts: int | None = None,
                  grid_given: bool = False) -> Front:
    """The front of ``problem``'s objective against ``tradeoff`` by ``method``
    (:func:`front_method`); the arguments as :func:`.sweep.compute` takes them."""
    chosen = front_method(method, problem, grid_given)
    if chosen == "nsga2":
        from .nsga2 import compute

        return compute(problem, tradeoff, points, range_, progress=progress, tolerance=tolerance)
    if chosen == "shooting":
        from .exact import compute

        return compute(problem, tradeoff, points, range_, progress=progress, tolerance=tolerance, jobs=jobs,
                       global_phase=global_phase, starts=starts)
    from .sweep import compute

    return compute(problem, tradeoff, points, range_, grid, progress=progress, tolerance=tolerance,
                   jobs=jobs, global_phase=global_phase, starts=starts)
