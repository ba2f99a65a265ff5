"""Load cases: one design tuned against many scenarios at once.

A config file (``qcar optimize --config``) or a study's ``[optimize]`` table
may hold ``[[scenarios]]`` entries, each a load case with its own road,
speed, seed, duration, sampling, vehicle parameter overrides (payload ``mp``,
a laden ``ms``, ...), ``weight`` and, optionally, its own ``[limits]``.

* Every constraint holds in every case. A limit is the case's own entry in
  ``[scenarios.limits]``, else the shared ``[limits]`` / ``--limit`` value,
  else the case's nominal design's own value.
* ``aggregate = "mean"``: the weighted mean of the cases' objectives;
  ``"max"``: the worst case, as an epigraph variable ``t >= f_c``.
* Each case is a complete single-scenario :class:`DesignProblem`
  (:attr:`LoadCase.problem`), so its nominal values, limits and
  verification are exactly those of a one-scenario run.
"""
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from .errors import UsageError

#: Keys of one ``[[scenarios]]`` entry.
SCENARIO_KEYS = ("name", "road", "speed_kmh", "seed", "duration_s", "dt", "lead_in_s", "weight",
                 "parameters", "limits")
#: Scenario fields an entry may set (as :class:`qcar.models.scenario.Scenario`).
FIELDS = ("road", "speed_kmh", "seed", "duration_s", "dt", "lead_in_s")
#: How the cases' objectives combine.
AGGREGATES = ("mean", "max")
#: At most this many load cases in one problem.
MAX_CASES = 100


@dataclass(frozen=True)
class LoadCase:
    """One load case: a label, its weight and its single-scenario problem."""

    name: str
    weight: float
    problem: Any  # DesignProblem (optimizer.formulation.problem imports this module)
    overrides: dict[str, float]


def check_aggregate(value: Any) -> str:
    """``mean`` or ``max``, else a one-line :class:`UsageError`."""
    if value not in AGGREGATES:
        raise UsageError(f"unknown aggregate '{value}' (known: {', '.join(AGGREGATES)})")
    return value


def check_entries(entries: Any, where: str = "") -> list[dict[str, Any]]:
    """Key- and type-check ``[[scenarios]]`` entries; a bad key names the entry.

    Returns the entries as plain dicts; values are checked again, with the
    model, when the problem is built.
    """
    from .errors import suggest as _suggest

    pre = f"{where}: " if where else ""
    if not isinstance(entries, list) or not entries or not all(isinstance(e, dict) for e in entries):
        raise UsageError(f"{pre}scenarios must be a non-empty array of tables ([[scenarios]])")
    if len(entries) > MAX_CASES:
        raise UsageError(f"{pre}at most {MAX_CASES} scenarios, got {len(entries)}")
    out = []
    for i, e in enumerate(entries, 1):
        label = f"{pre}scenario {i}"
        for k in e:
            if k not in SCENARIO_KEYS:
                raise UsageError(f"{label}: unknown key '{k}'{_suggest(k, SCENARIO_KEYS)}")
        for k in ("parameters", "limits"):
            if k in e and not isinstance(e[k], dict):
                raise UsageError(f"{label}: [scenarios.{k}] must be a table")
        if "weight" in e:
            w = e["weight"]
            if isinstance(w, bool) or not isinstance(w, (int, float)) or not math.isfinite(w) or w <= 0:
                raise UsageError(f"{label}: weight must be a finite number > 0, got {w!r}")
        if "name" in e and not isinstance(e["name"], str):
            raise UsageError(f"{label}: name must be a string")
        out.append(dict(e))
    return out


def case_name(entry: Mapping[str, Any], index: int) -> str:
    """An entry's ``name``, or a label from what it sets (``mp=55, 80 km/h``)."""
    if entry.get("name"):
        return str(entry["name"])
    parts = [f"{k}={v:g}" for k, v in (entry.get("parameters") or {}).items()
             if isinstance(v, (int, float))]
    if "road" in entry:
        parts.append(str(entry["road"]))
    if "speed_kmh" in entry:
        v = entry["speed_kmh"]
        # a label only: a value of the wrong type is reported by the checks that follow, by key
        parts.append(f"{v:g} km/h" if isinstance(v, (int, float)) and not isinstance(v, bool)
                     else f"{v!r} km/h")
    if "seed" in entry:
        parts.append(f"seed {entry['seed']}")
    return ", ".join(parts) or f"scenario {index}"


def aggregate_values(values: Sequence[float], weights: Sequence[float], how: str) -> float:
    """The weighted mean or the maximum of per-case objective values."""
    if how == "max":
        return float(max(values))
    return float(sum(w * v for w, v in zip(weights, values)) / sum(weights))
