"""Back-off: tighten the solver's limits until the exact re-simulation holds them.

Collocation sees a peak only at its collocation points, so its optimum can sit
a fraction of a percent over a limit when the exact simulator (every sample)
re-checks it; on a coarse grid (``--grid-rate 50``) the tyre-force peak is
under-resolved by 1-3 %. The limits are parameters of the NLP, so the remedy
costs a warm solve, not a rebuild: each limit that the re-simulated design
exceeds is tightened in the NLP by the measured excess,

    nlp_limit <- nlp_limit * limit / resimulated,

and the NLP is warm-solved again from its previous solution, until the
re-simulated design meets every limit within the status tolerance (a few
rounds at most: the gap between collocation and the exact simulator changes
little between neighbouring designs). The true limits are never changed: the
status is always judged against them.
"""
from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

#: Warm solves after the first one, at most.
MAX_ROUNDS = 4


def margins(resim: Mapping[str, float], limits: Mapping[str, float]) -> dict[str, float]:
    """Relative margin of each limit on re-simulation, ``1 - value / limit``.

    Positive inside the limit, negative over it (``-0.002`` is 0.2 % over).
    """
    return {c: 1.0 - resim[c] / lim for c, lim in limits.items()}


def over(resim: Mapping[str, float], limits: Mapping[str, float], tolerance: float) -> dict[str, float]:
    """The limits exceeded by more than ``tolerance`` (relative), with their excess."""
    return {c: -m for c, m in margins(resim, limits).items() if -m > tolerance}


@dataclass
class Backoff:
    """Outcome of :func:`solve_with_backoff`.

    Attributes
    ----------
    solution : Any
        The last solve's solution (it has ``values`` and ``success``).
    resim : dict
        Its exact re-simulated measures.
    nlp_limits : dict
        The limits the last solve was given (the true ones where no back-off
        was needed).
    rounds : int
        Warm re-solves with tightened limits (0: the first solve held).
    history : list of dict
        Per solve: the NLP limits, the re-simulated excess over each true
        limit, the solver's iterations and wall time (s).
    """

    solution: Any
    resim: dict[str, float]
    nlp_limits: dict[str, float]
    rounds: int
    history: list[dict[str, Any]] = field(default_factory=list)


def solve_with_backoff(solve: Callable[[dict[str, float], Any], Any],
                       evaluate: Callable[[Mapping[str, float]], dict[str, float]],
                       limits: Mapping[str, float], tolerance: float,
                       max_rounds: int = MAX_ROUNDS, first: Any = None,
                       nlp_limits: Mapping[str, float] | None = None,
                       first_resim: Mapping[str, float] | None = None) -> Backoff:
    """Solve, re-simulate, and tighten violated limits until the design holds.

    Parameters
    ----------
    solve : callable
        ``solve(nlp_limits, previous) -> solution``; ``previous`` is ``None``
        for the first solve, else the previous solution (to warm-start from).
    evaluate : callable
        Exact re-simulation of a design's ``values`` (SI) to its measures.
    limits : mapping
        The true limits (constraint name -> value in its unit).
    tolerance : float
        Relative excess accepted on re-simulation (the status rule's).
    max_rounds : int
        Tightened re-solves at most.
    first : solution, optional
        An already computed first solution for ``nlp_limits``.
    nlp_limits : mapping, optional
        The limits of the first solve (default the true ones), e.g. corrected
        beforehand by the solver's measured bias at its start design.
    first_resim : mapping, optional
        The re-simulated measures of ``first``, if already known.

    Returns
    -------
    Backoff
        The last solution. It stops early when a solve does not converge (a
        tightened limit may be infeasible); the caller judges the status.
    """
    nlp = dict(limits if nlp_limits is None else nlp_limits)
    sol = first if first is not None else solve(nlp, None)
    history: list[dict[str, Any]] = []
    rounds = 0
    while True:
        resim = dict(first_resim) if first_resim is not None and rounds == 0 else evaluate(sol.values)
        excess = over(resim, limits, tolerance)
        history.append({"nlp_limits": dict(nlp), "excess": {c: -m for c, m in margins(resim, limits).items()},
                        "iterations": int(getattr(sol, "iterations", 0)),
                        "wall_s": float(getattr(sol, "wall_s", 0.0))})
        if not excess or not sol.success or rounds >= max_rounds:
            return Backoff(sol, resim, nlp, rounds, history)
        for c in excess:
            nlp[c] = nlp[c] * limits[c] / resim[c]
        rounds += 1
        sol = solve(dict(nlp), sol)
