"""Validation of a sweep's settings: the trade-off, the number of points, the range."""
from __future__ import annotations

from typing import Any

import numpy as np
from qcar.models.vehicle import DEFAULT_MODEL, get_model

from ..formulation.errors import UsageError
from ..formulation.objectives import CONSTRAINTS, check_constraint
from ..formulation.spec import parse_pair

DEFAULT_POINTS = 15
MAX_POINTS = 1000


def parse_range(text: Any) -> tuple[float, float]:
    """A pair of numbers to ``(lo, hi)`` with ``0 < lo < hi``; one-line :class:`UsageError` otherwise
    (the command line's ``LO:HI`` text is split by :func:`optimizer.options.parse_float_pair` first)."""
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
