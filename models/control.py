"""Controlled suspensions: the control law of a car, parsed once from its spec.

A spec is ``LAW`` or ``LAW:NAME=VALUE,...`` (SI units); the laws and their defaults are
:data:`LAWS`:

- ``passive``: the car as its parameters give it (the default; no actuator).
- **semi-active** (``skyhook``, ``groundhook``, ``hybrid``): the main damper ``b2`` is replaced
  by a controlled damper of force ``c(t) v`` with ``c(t)`` in ``[c_min, c_max]`` (it can only
  dissipate). The desired force ``c_sky v2 - c_ground v3`` is realised as the nearest value in
  ``[min(c_min v, c_max v), max(c_min v, c_max v)]`` (clipped continuous sky-hook), ``v = v2 - v3``.
- **active** ``lqr``: an actuator force ``d`` between body and wheel (``-d`` on the body, ``+d``
  on the wheel, as ``f_susp``), in parallel with ``k2`` and ``b2``, from the full-state LQR gain of
  the vehicle and its 8 Wk-filter states for the cost ``E[a_w^2 + w_susp (x2 - x3)^2 + w_tire
  (f_tire/W)^2 + w_force d^2]`` (see :mod:`models.lqr`); with ``force_max`` the force saturates.
- **bounds** (``active-bound``, ``semi-active-bound``): clairvoyant optima over one record, found
  by an optimisation (``qcar optimize``, ``qcar pareto``), not laws a simulation can run.

:class:`ControlSpec` is frozen; :func:`parse` is the one parser (command line, TOML, API), and its
errors are :class:`ControlError` (a :class:`models.errors.UsageError`: one line, exit status 2).
"""
from __future__ import annotations

import difflib
import math
from dataclasses import dataclass
from typing import Any

from .errors import UsageError

#: Every law and its parameters' defaults (SI); None: optional, absent by default.
LAWS: dict[str, dict[str, float | None]] = {
    "passive": {},
    "skyhook": {"c_sky": 2500.0, "c_min": 300.0, "c_max": 4000.0},
    "groundhook": {"c_ground": 2500.0, "c_min": 300.0, "c_max": 4000.0},
    "hybrid": {"c_sky": 2500.0, "c_ground": 1000.0, "c_min": 300.0, "c_max": 4000.0},
    "lqr": {"w_susp": 1.0e3, "w_tire": 1.0, "w_force": 1.0e-6, "force_max": None},
    "active-bound": {"force_max": 1000.0, "rate_max": None},
    "semi-active-bound": {"c_min": 300.0, "c_max": 4000.0},
}

#: Laws whose controlled damper replaces b2 (force c(t) v, c in [c_min, c_max]).
SEMI_ACTIVE = ("skyhook", "groundhook", "hybrid")
#: Causal active laws (an actuator force in parallel with k2 and b2).
ACTIVE = ("lqr",)
#: Clairvoyant optima over one record (an optimisation, not a law to simulate).
BOUNDS = ("active-bound", "semi-active-bound")

#: Units of every control parameter.
UNITS: dict[str, str] = {
    "c_sky": "N s/m", "c_ground": "N s/m", "c_min": "N s/m", "c_max": "N s/m",
    "w_susp": "1/s^4", "w_tire": "m^2/s^4", "w_force": "1/kg^2",
    "force_max": "N", "rate_max": "N/s",
}

#: The semi-active laws' parameters as the vehicle model reads them (models/vehicle.py): every
#: semi-active car carries all four, the gain a law does not use being 0.
SEMI_ACTIVE_PARAMETERS = ("c_sky", "c_ground", "c_min", "c_max")

#: Each semi-active law's gains, the design variables ``qcar optimize --control LAW`` may tune
#: (``--design c_sky,c_min,c_max``); by default it tunes them all.
GAINS: dict[str, tuple[str, ...]] = {law: tuple(LAWS[law]) for law in SEMI_ACTIVE}

#: Parameters that must be > 0 (the others >= 0).
_POSITIVE = ("w_force", "force_max", "rate_max")


class ControlError(UsageError):
    """A malformed control spec (unknown law or key, a bad value): one line, exit status 2."""


@dataclass(frozen=True)
class ControlSpec:
    """A control law and its parameters (SI), every default filled in.

    Attributes
    ----------
    law : str
        A key of :data:`LAWS`.
    values : tuple of (str, float)
        The law's parameters in :data:`LAWS` order; optional ones only when given.
    """

    law: str = "passive"
    values: tuple[tuple[str, float], ...] = ()

    @property
    def parameters(self) -> dict[str, float]:
        """The parameters as a dict (SI)."""
        return dict(self.values)

    def get(self, name: str, default: Any = None) -> Any:
        """One parameter's value, or ``default``."""
        return self.parameters.get(name, default)

    @property
    def passive(self) -> bool:
        """No control: today's car."""
        return self.law == "passive"

    @property
    def semi_active(self) -> bool:
        """A controlled damper replaces b2 (:data:`SEMI_ACTIVE`)."""
        return self.law in SEMI_ACTIVE

    @property
    def active(self) -> bool:
        """A causal actuator force law (:data:`ACTIVE`)."""
        return self.law in ACTIVE

    @property
    def bound(self) -> bool:
        """A clairvoyant optimum over one record (:data:`BOUNDS`)."""
        return self.law in BOUNDS

    def vehicle_parameters(self) -> dict[str, float]:
        """The parameters the vehicle model reads for this law (semi-active laws: all of
        :data:`SEMI_ACTIVE_PARAMETERS`, an unused gain 0; others: none)."""
        if not self.semi_active:
            return {}
        p = self.parameters
        return {k: float(p.get(k, 0.0)) for k in SEMI_ACTIVE_PARAMETERS}

    def replace(self, **values: float) -> ControlSpec:
        """The same law with some parameters changed (checked as :func:`parse` checks them)."""
        merged = {**self.parameters, **values}
        return _make(self.law, merged)

    def __str__(self) -> str:
        """The canonical spec text (every parameter, ``%.17g``-exact): ``parse(str(c)) == c``."""
        if not self.values:
            return self.law
        return self.law + ":" + ",".join(f"{k}={_fmt(v)}" for k, v in self.values)


def _fmt(v: float) -> str:
    return repr(float(v)) if float(v) != int(v) or abs(v) >= 1e16 else str(int(v))


def _near(name: str, valid) -> str:
    valid = list(valid)
    close = [v for v in valid if v.startswith(name) or name.startswith(v)][:1] or \
        difflib.get_close_matches(name, valid, n=1, cutoff=0.5)
    return f" (did you mean '{close[0]}'?)" if close else f" (valid: {', '.join(valid) or 'none'})"


def parse(text: Any) -> ControlSpec:
    """The :class:`ControlSpec` of a spec ``LAW[:NAME=VALUE,...]`` (or a ControlSpec, as it is).

    Raises
    ------
    ControlError
        An unknown law or parameter, a parameter given twice, a value that is not a finite
        number, a negative gain, a force or rate limit or ``w_force`` that is not > 0, or
        ``c_min > c_max``.
    """
    if isinstance(text, ControlSpec):
        return _make(text.law, text.parameters)
    if not isinstance(text, str):
        raise ControlError(f"control must be a spec string such as 'skyhook:c_sky=2500', got {text!r}")
    law, sep, rest = text.strip().partition(":")
    law = law.strip()
    if law not in LAWS:
        raise ControlError(f"unknown control law '{law}'{_near(law, LAWS)}")
    given: dict[str, float] = {}
    if sep and not rest.strip():
        raise ControlError(f"control {law}: nothing after ':' (give NAME=VALUE pairs or the law alone)")
    for item in rest.split(",") if sep else ():
        name, eq, value = item.partition("=")
        name, value = name.strip(), value.strip()
        if not eq or not name or not value:
            raise ControlError(f"control {law}: expected NAME=VALUE, got '{item.strip()}'")
        if name not in LAWS[law]:
            raise ControlError(f"control {law}: unknown parameter '{name}'{_near(name, LAWS[law])}")
        if name in given:
            raise ControlError(f"control {law}: {name} is given twice")
        try:
            given[name] = float(value)
        except ValueError:
            raise ControlError(f"control {law}: {name} must be a number ({UNITS[name]}), "
                               f"got '{value}'") from None
    return _make(law, given)


def _make(law: str, given: dict[str, Any]) -> ControlSpec:
    """Defaults filled in, every value checked."""
    if law not in LAWS:
        raise ControlError(f"unknown control law '{law}'{_near(law, LAWS)}")
    values = []
    for name, default in LAWS[law].items():
        v = given.get(name, default)
        if v is None:
            continue
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ControlError(f"control {law}: {name} must be a number ({UNITS[name]}), got {v!r}")
        v = float(v)
        if not math.isfinite(v):
            raise ControlError(f"control {law}: {name} must be finite, got {v!r}")
        if name in _POSITIVE and v <= 0:
            raise ControlError(f"control {law}: {name} must be > 0 {UNITS[name]}, got {v:g}")
        if v < 0:
            raise ControlError(f"control {law}: {name} must be >= 0 {UNITS[name]}, got {v:g}")
        values.append((name, v))
    bad = [k for k in given if k not in LAWS[law]]
    if bad:
        raise ControlError(f"control {law}: unknown parameter '{bad[0]}'{_near(bad[0], LAWS[law])}")
    p = dict(values)
    if "c_min" in p and p["c_min"] > p["c_max"]:
        raise ControlError(f"control {law}: c_min must be <= c_max, got c_min={p['c_min']:g} > "
                           f"c_max={p['c_max']:g} N s/m")
    return ControlSpec(law, tuple(values))


#: No control.
PASSIVE = ControlSpec()


def describe_laws() -> str:
    """Every law with its parameters' defaults, for help texts."""
    parts = []
    for law, params in LAWS.items():
        if not params:
            parts.append(law)
            continue
        items = [f"{k}={_fmt(v)}" if v is not None else f"[{k}=..]" for k, v in params.items()]
        parts.append(f"{law}:{','.join(items)}")
    return " | ".join(parts)


def check_simulable(spec: ControlSpec) -> ControlSpec:
    """``spec`` if a simulation can run it; a bound (an optimisation) is a :class:`ControlError`."""
    if spec.bound:
        raise ControlError(f"control {spec.law} is a clairvoyant optimum over one record, not a law "
                           f"to simulate: find it with qcar optimize --control {spec.law}")
    if spec.law not in SIMULATED:
        raise ControlError(f"control {spec.law}: this version simulates {', '.join(SIMULATED)} only")
    return spec


#: The laws the simulator runs.
SIMULATED = ("passive", *SEMI_ACTIVE, *ACTIVE)


def element_parameters(spec: ControlSpec, given: dict, nonlinear: dict) -> dict:
    """The semi-active damper's parameters for the vehicle model: the law's gains
    (:meth:`ControlSpec.vehicle_parameters`) updated by ``given`` (design values, floats or one
    per design), checked against each other and against the car's ``nonlinear`` elements.

    Raises
    ------
    models.parameters.ParameterError
        A gain given without a semi-active law, a negative or non-finite gain, ``c_min > c_max``,
        or a semi-active law with ``b2_rebound`` or ``damper_curve`` (the controlled damper
        replaces the damper).
    """
    import numpy as np

    from .parameters import ParameterError, _finite

    if not spec.semi_active:
        if given:
            raise ParameterError(f"parameter {next(iter(given))} is a semi-active law's gain: it needs "
                                 "--control skyhook, groundhook or hybrid")
        return {}
    clash = [k for k in ("b2_rebound", "damper_curve") if k in nonlinear]
    if clash:
        raise ParameterError(f"{clash[0]} has no meaning with --control {spec.law}: the controlled damper "
                             "replaces the suspension damper")
    out = spec.vehicle_parameters()
    for k, v in given.items():
        arr = _finite(k, v)
        if np.any(arr < 0):
            raise ParameterError(f"parameter {k} must be >= 0 N s/m, got {float(arr.min()):g}")
        out[k] = float(arr) if arr.ndim == 0 else arr.reshape(-1)
    if np.any(np.asarray(out["c_min"]) > np.asarray(out["c_max"])):
        raise ParameterError("c_min must be <= c_max (N s/m)")
    return out
