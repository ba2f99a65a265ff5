"""Trade-off (Pareto) fronts by an epsilon-constraint sweep of one limit.

The objective (default ``wrms``) is minimised while the limit on one
trade-off measure (``susp_defl``, ``tire_load``, ``seat_defl`` or an r.m.s.
variant) is swept across its useful range; the other constraints keep their
limits (by default the nominal design's own values, as in ``qcar optimize``).

Three methods compute a front (:mod:`.methods` chooses): ``shooting``, the
default for one record, solves every point by SLSQP on the exact simulator
(:mod:`.exact`); ``collocation`` is the IPOPT sweep described below
(:mod:`.sweep`); ``nsga2`` reads the points from a pymoo NSGA-II run
(:mod:`.nsga2`). The rest of this text describes the collocation sweep.

* **One NLP.** The collocation NLP is built once; the swept limit is one of
  its parameters, so every point changes a number, not the problem.
* **The range, found automatically** (unless given):

  - the *loose end* is the trade-off measure's value at the optimum with the
    trade-off constraint relaxed (ten times its nominal value, raised again
    if it is still active), i.e. where the constraint stops being active;
    that solve is the loose end point itself;
  - the *tight end* is the smallest value of the trade-off measure that the
    other constraints and the bounds allow: one extra solve of the same NLP
    with the swept limit turned into a variable ``e`` and minimised
    (epigraph form, ``|measure| <= e``). A bisection on feasibility was the
    alternative, but it needs many solves and each infeasible one is the
    most expensive kind IPOPT does (restoration, often to the iteration
    limit). The end point sits ``TIGHT_MARGIN`` above the minimum, because
    at the minimum itself the feasible set is a single design, without an
    interior (measured: 500 iterations without convergence).

* **Two chains that meet in the middle.** The tight half of the points is
  solved from the tight end towards the middle, the first from the epigraph
  optimum (primal; a feasible design at that limit); the loose half from the
  loose end (the relaxed optimum) towards the middle. Every further point
  warm-starts from its chain neighbour's primal and dual solution. Measured
  on the default problem: a single sweep from loose to tight took up to 122
  iterations a point on the steep, tight side (8-24 going the other way),
  while on the flat side both directions take 6-13. The two chains run side
  by side in two processes (``jobs``), and the front does not depend on it:
  each chain is the same sequence of solves either way. A warm solve that has
  not converged within ``WARM_MAX_ITER`` iterations is restarted cold from the
  nominal design (measured on the default tyre-load front: one warm start ran
  out at 500 iterations and the next took 335, where cold solves took 26-27).
* **Verification.** Every point is re-simulated with the exact time stepper
  (one batched simulation of all points and the nominal design); its status
  follows :mod:`optimizer.optimization.driver`'s rules against its own limits.
* **Non-dominated filtering** on (re-simulated trade-off measure,
  re-simulated objective) among the verified points. Dominated, infeasible
  and failed points stay in the output, flagged.

Modules, one concept each: :mod:`.settings` (validation), :mod:`.front`
(result types, dominance), :mod:`.solves` (the range solves), :mod:`.sweep`
(the collocation sweep, :func:`compute`), :mod:`.exact` (the shooting front),
:mod:`.nsga2`, :mod:`.methods` (:func:`compute_front`, the one entry point) and
:mod:`.writers` (files and terminal lines); the study kind is
:mod:`optimizer.study.pareto`.
"""
from __future__ import annotations

import importlib

from .front import DOMINANCE_RTOL, Front, Point, front_status, mark_dominated
from .settings import DEFAULT_POINTS, MAX_POINTS, check_settings, parse_range

#: Names served from the heavier submodules on first use (they import CasADi).
_LAZY = {
    "compute_front": "methods", "front_method": "methods", "FRONT_METHODS": "methods",
    "compute": "sweep", "resimulate": "sweep", "default_jobs": "sweep", "MAX_JOBS": "sweep",
    "TIGHT_MARGIN": "sweep", "RELAX_FACTOR": "solves",
    "write": "writers", "csv_text": "writers", "csv_columns": "writers", "document": "writers",
    "rows": "writers", "plot": "writers", "findings": "writers", "progress_bar": "writers",
    "summary_lines": "writers", "time_line": "writers",
    "metric_columns": "writers", "LEAD_METRICS": "writers", "PARAM_COLUMNS": "writers",
}

__all__ = ["DEFAULT_POINTS", "DOMINANCE_RTOL", "MAX_POINTS", "Front", "Point", "check_settings",
           "front_status", "mark_dominated", "parse_range", *_LAZY]


def __getattr__(name: str):
    """The sweep and the writers, imported when first asked for (start-up time)."""
    if name in _LAZY:
        return getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
