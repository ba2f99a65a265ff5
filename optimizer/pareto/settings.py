"""Validation of a sweep's settings: the trade-off, the number of points, the range, the method.

A front is asked for by a :class:`FrontSpec`, built from the command line's options,
a ``--config`` file's ``[pareto]`` table, a study's ``[pareto]`` table or the Python
API's arguments, and checked by its one :meth:`FrontSpec.validate`.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from qcar.models.vehicle import DEFAULT_MODEL, get_model

from ..formulation.errors import UsageError, suggest
from ..formulation.objectives import CONSTRAINTS, check_constraint
from ..formulation.spec import STATIONARY_METHOD, ProblemSpec, describe, parse_pair

DEFAULT_POINTS = 15
MAX_POINTS = 1000

#: The methods a user can ask for (``qcar pareto --method``, ``[pareto] method``).
FRONT_METHODS = ("shooting", "collocation", "nsga2")
#: Keys of a ``[pareto]`` table; a study's also takes :data:`GRID_KEYS` (its
#: ``[optimize]`` table has no ``[grid]``).
FRONT_KEYS = ("tradeoff", "points", "range", "method")
GRID_KEYS = ("intervals_per_s", "degree")


def choose_method(requested: Any, statistic: str | None = None, cases: bool = False,
                  grid_given: bool = False) -> str | None:
    """The front's method from ``requested`` (None: the default): the one rule.

    With ``statistic`` None only the name is checked (the problem is not known yet);
    otherwise ``shooting`` for one record and ``collocation`` for load cases or a
    given collocation grid by default, the stationary statistic's Lyapunov NLP always
    for it, and an error for a method that cannot solve the problem.
    """
    if requested is not None and not isinstance(requested, str):
        raise UsageError(f"the front's method must be a string, got {describe(requested)}")
    if statistic == "stationary" and requested in (None, "collocation", STATIONARY_METHOD):
        return STATIONARY_METHOD
    if requested is not None and requested not in FRONT_METHODS:
        if statistic is None and requested == STATIONARY_METHOD:
            return requested  # the stationary statistic's: checked with the problem
        raise UsageError(f"unknown front method '{requested}' ({', '.join(FRONT_METHODS)})")
    if statistic is None:
        return requested
    if statistic == "stationary":
        raise UsageError(f"--method {requested} computes fronts of the record statistic; "
                         "--statistic stationary uses its Lyapunov NLP")
    if requested is None:
        return "collocation" if cases or grid_given else "shooting"
    if requested != "collocation" and cases:
        raise UsageError(f"--method {requested} computes fronts of one record; load cases use "
                         "--method collocation")
    if requested != "collocation" and grid_given:
        raise UsageError("--grid-rate and --degree set the collocation grid: they apply to "
                         f"--method collocation, not {requested}")
    return requested


@dataclass(frozen=True)
class FrontSpec:
    """A front as asked for: the trade-off, points, range and method (None: the default).

    ``grid`` is a study's ``intervals_per_s`` and ``degree`` (the command line and the
    API give the grid with the problem). Build one with :meth:`from_mapping` (a
    ``[pareto]`` table) or the keywords, combine with :meth:`merged`, check with
    :meth:`validate`.
    """

    tradeoff: Any = None
    points: Any = None
    range: Any = None
    method: Any = None
    grid: Mapping[str, Any] = field(default_factory=dict)

    @classmethod
    def from_mapping(cls, data: Any, where: str = "", study: bool = False) -> FrontSpec:
        """A spec from a ``[pareto]`` table; an unknown key names the nearest valid one
        (``where`` prefixes the messages; ``study``: the grid keys are valid too)."""
        pre = f"{where}: " if where else ""
        valid = FRONT_KEYS + (GRID_KEYS if study else ())
        if not isinstance(data, Mapping):
            raise UsageError(f"{pre}[pareto] must be a table")
        for k in data:
            if k not in valid:
                raise UsageError(f"{pre}unknown key '{k}' in [pareto]{suggest(k, valid)}")
        return cls(**{k: data[k] for k in FRONT_KEYS if k in data},
                   grid={k: data[k] for k in GRID_KEYS if k in data})

    def merged(self, **changes: Any) -> FrontSpec:
        """The spec with ``changes`` applied (an explicit command line wins); None changes nothing."""
        return replace(self, **{k: v for k, v in changes.items() if v is not None})

    def validate(self, model: str = DEFAULT_MODEL, limits: Mapping[str, Any] | None = None,
                 statistic: str | None = None, cases: bool = False) -> FrontSpec:
        """Check every setting before any work; returns the spec normalised (the points
        filled in, the range a pair of floats or None, the grid's values checked).

        ``limits`` are the problem's (the trade-off's own limit is what is swept);
        ``statistic`` and ``cases`` the problem's, when known (:func:`choose_method`).
        """
        points = DEFAULT_POINTS if self.points is None else self.points
        tradeoff, points, rng = check_settings(self.tradeoff, points, self.range, model, dict(limits or {}))
        grid = ProblemSpec(grid=dict(self.grid)).validate_grid()
        choose_method(self.method, statistic, cases, bool(grid))
        return replace(self, tradeoff=tradeoff, points=points, range=rng, grid=grid)


def parse_range(text: Any) -> tuple[float, float]:
    """A pair of numbers to ``(lo, hi)`` with ``0 < lo < hi``; one-line :class:`UsageError` otherwise
    (the command line's ``LO:HI`` text is split by
    :func:`optimizer.formulation.options.parse_float_pair` first)."""
    try:
        lo, hi = parse_pair(text, "--range")
    except UsageError as exc:
        if "must be a number" in str(exc) or "a pair" in str(exc):
            raise UsageError(f"range must be two numbers [LO, HI] (--range LO:HI), got {text!r}") from None
        raise
    if lo <= 0:
        raise UsageError(f"--range: LO must be > 0, got {lo:g}")
    return lo, hi


def check_settings(tradeoff: Any, points: Any, range_: Any = None, model: str = DEFAULT_MODEL,
                   limits: dict | None = None) -> tuple[str, int, tuple[float, float] | None]:
    """Validate the sweep settings before any work.

    Returns ``(tradeoff, points, range or None)``.

    Raises
    ------
    UsageError
        Unknown trade-off, one that does not apply to ``model``, ``points``
        not a whole number >= 2, a range with LO >= HI, or a ``limits``
        entry for the trade-off itself (its limit is what is swept).
    """
    known = ", ".join(CONSTRAINTS)
    if tradeoff is None:
        raise UsageError(f"--tradeoff is required (one of {known})")
    if not isinstance(tradeoff, str):
        raise UsageError(f"unknown trade-off {tradeoff!r} (known: {known})")
    try:
        mdl = get_model(model)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    check_constraint(tradeoff, mdl, "trade-off")
    if isinstance(points, bool) or not isinstance(points, (int, np.integer)):
        raise UsageError(f"--points must be a whole number >= 2, got {points!r}")
    if points < 2:
        raise UsageError(f"--points must be >= 2, got {points}")
    if points > MAX_POINTS:
        raise UsageError(f"--points must be <= {MAX_POINTS}, got {points}")
    rng = None if range_ is None else parse_range(range_)
    if limits and tradeoff in limits:
        raise UsageError(f"--limit {tradeoff}: that is the trade-off, whose limit is swept; "
                         "give its range with --range LO:HI")
    return tradeoff, int(points), rng
