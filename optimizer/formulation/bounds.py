"""Design variables that end on a bound of their box."""
from __future__ import annotations

from collections.abc import Mapping

#: Relative distance to a bound within which a variable counts as on it.
AT_BOUND_RTOL = 1e-3


def parameters_at_bound(values: Mapping[str, float], bounds: Mapping[str, tuple[float, float]],
                        rtol: float = AT_BOUND_RTOL) -> dict[str, dict[str, float | str]]:
    """The design variables within ``rtol`` (0.1 %) of a bound, and which bound.

    The distance is relative to the bound's own value; for a bound of 0 it is
    relative to the width of the box.

    Returns
    -------
    dict
        ``name -> {"bound": "lower" | "upper", "limit": bound (SI), "value": value (SI)}``,
        in the order of ``bounds``.
    """
    out: dict[str, dict[str, float | str]] = {}
    for name, (lo, hi) in bounds.items():
        if name not in values:
            continue
        v = float(values[name])
        for side, b in (("lower", lo), ("upper", hi)):
            ref = abs(b) if b != 0 else abs(hi - lo)
            if abs(v - b) <= rtol * ref:
                out[name] = {"bound": side, "limit": float(b), "value": v}
                break
    return out
