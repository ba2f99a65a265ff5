"""Config files (TOML) for ``qcar optimize`` and ``qcar pareto``.

Keys: ``model``, ``objective``, ``design`` (list or comma string), ``method``,
``statistic`` (record or stationary), ``sigma`` (K of the stationary K sigma limits),
``[[scenarios]]`` load cases and ``aggregate`` (mean or max; see :mod:`optimizer.formulation.scenarios`),
``[scenario]`` (road, speed_kmh, duration_s, seed, dt, lead_in_s),
``[parameters]`` (vehicle overrides, SI, the nonlinear elements' too), ``[damper]``
(``curve = "FILE.csv"``, relative to the config file), ``[bounds]`` (name = [lo, hi]),
``[limits]`` (name = value), ``[grid]`` (intervals_per_s, degree) and, for
pareto, ``[pareto]`` (tradeoff, points, range = [lo, hi], method = shooting,
collocation or nsga2; ``qcar pareto`` also reads a top-level ``method``, as
``qcar optimize`` does). Command-line
options override the file.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

from .errors import UsageError, suggest
from .spec import ProblemSpec, read_toml


def load(path: str, allow_pareto: bool = False) -> dict[str, Any]:
    """Read and key-check a config file; a bad key names the file and the nearest valid key.

    Returns the file's tables; ``spec`` of it is :func:`spec_of`; its ``[pareto]`` table is
    read by :meth:`optimizer.pareto.settings.FrontSpec.from_mapping`.
    """
    p = Path(path)
    data = read_toml(p)
    top = ProblemSpec.keys() + ("damper",) + (("pareto",) if allow_pareto else ())
    for k in data:
        if k not in top:
            raise UsageError(f"{p}: unknown key '{k}'{suggest(k, top)}")
    if "damper" in data:  # the curve file, read now (relative to this file): a table of parameters
        from . import dampercurve

        table = data.pop("damper")
        params = data.get("parameters", {})
        if not isinstance(params, dict):
            raise UsageError(f"{p}: [parameters] must be a table")
        if "damper_curve" in params:
            raise UsageError(f"{p}: the damper table is given twice ([damper] curve and "
                             "[parameters] damper_curve)")
        data["parameters"] = {**params, "damper_curve": dampercurve.from_table(table, p.parent, str(p))}
    spec_of(data, str(p))  # the problem's keys and types now; its values and rules: ProblemSpec.validate
    return data


def spec_of(data: dict[str, Any], where: str = "") -> ProblemSpec:
    """The :class:`ProblemSpec` of a loaded config (its ``[pareto]`` table aside)."""
    return ProblemSpec.from_mapping({k: v for k, v in data.items() if k != "pareto"}, where)
