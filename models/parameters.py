"""Vehicle parameter sets: nominal values, units and validation.

All values are SI: masses in kg, stiffnesses in N/m, dampings in N s/m.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from .errors import ParameterError

#: Units of every vehicle parameter, for help texts and file documentation.
UNITS: dict[str, str] = {
    "mp": "kg", "ms": "kg", "mu": "kg",
    "b1": "N s/m", "b2": "N s/m", "bt": "N s/m",
    "k1": "N/m", "k2": "N/m", "kt": "N/m",
}

#: Human-readable meaning of every parameter.
DESCRIPTIONS: dict[str, str] = {
    "mp": "passenger + seat mass",
    "ms": "sprung (body) mass, quarter car",
    "mu": "unsprung (wheel) mass",
    "b1": "seat damping",
    "b2": "suspension damping",
    "bt": "tyre damping",
    "k1": "seat stiffness",
    "k2": "suspension stiffness",
    "kt": "tyre stiffness",
}

#: Parameters that must be strictly positive; all others must be >= 0.
STRICTLY_POSITIVE = frozenset({"mp", "ms", "mu", "kt"})

#: Standard gravity (m/s^2), for the static wheel load.
G0 = 9.80665


def _finite(name: str, value: Any) -> np.ndarray:
    """``value`` of parameter ``name`` as a float array, every entry finite (else a
    :class:`ParameterError` that names the parameter)."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"parameter {name} must be a number, got {value!r}") from None
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"parameter {name} must be finite, got {value!r}")
    return arr


def validate(values: Mapping[str, Any], allowed: tuple[str, ...]) -> dict[str, Any]:
    """Check a parameter mapping and return it as floats or float arrays.

    Parameters
    ----------
    values : mapping
        Parameter name to a scalar or an array of values (SI units).
    allowed : tuple of str
        The names the model knows.

    Returns
    -------
    dict
        The same values as floats (scalars) or 1-D float arrays.

    Raises
    ------
    ParameterError
        If a name is unknown, a value is not finite, a mass or ``kt`` is not
        > 0, or a stiffness or damping is < 0. The message names the parameter.
    """
    out: dict[str, Any] = {}
    for name, value in values.items():
        if name not in allowed:
            raise ParameterError(
                f"unknown vehicle parameter '{name}' (known: {', '.join(allowed)})"
            )
        arr = _finite(name, value)
        if name in STRICTLY_POSITIVE and np.any(arr <= 0):
            raise ParameterError(f"parameter {name} must be > 0 {UNITS[name]}, got {_show(arr)}")
        if np.any(arr < 0):
            raise ParameterError(f"parameter {name} must be >= 0 {UNITS[name]}, got {_show(arr)}")
        out[name] = float(arr) if arr.ndim == 0 else arr.reshape(-1)
    return out


def _show(arr: np.ndarray) -> str:
    bad = arr if arr.ndim == 0 else arr[(arr < 0) | (arr == arr.min())][:1]
    v = float(np.asarray(bad).reshape(-1)[0])
    return f"{v:g}" if math.isfinite(v) else str(v)


# ---- nonlinear elements (models/nonlinear.py) ---------------------------------------------

#: Units of the nonlinear elements' parameters. Each is optional: absent means the element is
#: not fitted (a dual-rate damper absent is the linear damper).
NONLINEAR_UNITS: dict[str, str] = {
    "b1_rebound": "N s/m", "b2_rebound": "N s/m",
    "stop_gap_compression": "m", "stop_gap_rebound": "m", "stop_k": "N/m",
    "tire_lift_off": "-", "arm_length": "m",
    "curve_offset": "N", "curve_rebound_scale": "-", "curve_compression_scale": "-",
    "damper_curve": "m/s, N",
}

NONLINEAR_DESCRIPTIONS: dict[str, str] = {
    "b1_rebound": "seat damping in rebound (extension); b1 is then the compression value",
    "b2_rebound": "suspension damping in rebound (extension); b2 is then the compression value",
    "stop_gap_compression": "free suspension travel in compression before the bump stop",
    "stop_gap_rebound": "free suspension travel in rebound before the rebound stop",
    "stop_k": "bump-stop stiffness",
    "tire_lift_off": "1: the tyre can leave the road (contact force >= 0); 0: it cannot",
    "arm_length": "lower control arm length (arm angle signals)",
    "curve_offset": "gas force of the damper table at zero velocity",
    "curve_rebound_scale": "factor on the damper table in rebound",
    "curve_compression_scale": "factor on the damper table in compression",
    "damper_curve": "measured damper force-velocity table, pairs (v, F), extension positive",
}


def validate_nonlinear(values: Mapping[str, Any], seat: bool = True) -> dict[str, Any]:
    """Check the nonlinear elements' parameters; return them as floats, float arrays and, for
    ``damper_curve``, a pair of 1-D arrays ``(velocities, forces)``.

    ``seat`` says whether the model has a seat damper (``b1_rebound``).

    Raises
    ------
    ParameterError
        On an unknown name, a value that is not finite or out of range, a gap without
        ``stop_k``, an ``arm_length`` not larger than a stop gap, ``b2_rebound`` with a table,
        or a table that is not monotone increasing or does not pass through (0, curve_offset).
    """
    out: dict[str, Any] = {}
    for name, value in values.items():
        if name not in NONLINEAR_UNITS or (name == "b1_rebound" and not seat):
            known = [n for n in NONLINEAR_UNITS if seat or n != "b1_rebound"]
            raise ParameterError(f"unknown nonlinear parameter '{name}' (known: {', '.join(known)})")
        if name == "damper_curve":
            out[name] = curve_arrays(value)
            continue
        arr = _finite(name, value)
        if name == "tire_lift_off":
            if arr.ndim or float(arr) not in (0.0, 1.0):
                raise ParameterError(f"parameter tire_lift_off must be 0 or 1, got {value!r}")
        elif name == "arm_length":
            if np.any(arr <= 0):
                raise ParameterError(f"parameter arm_length must be > 0 m, got {_show(arr)}")
        elif name != "curve_offset" and np.any(arr < 0):
            raise ParameterError(f"parameter {name} must be >= 0 {NONLINEAR_UNITS[name]}, got {_show(arr)}")
        out[name] = float(arr) if arr.ndim == 0 else arr.reshape(-1)
    gaps = [g for g in ("stop_gap_compression", "stop_gap_rebound") if g in out]
    if gaps and "stop_k" not in out:
        raise ParameterError(f"{gaps[0]} needs stop_k (N/m), the bump-stop stiffness")
    if "arm_length" in out:
        for gap in gaps:
            if np.any(np.asarray(out["arm_length"]) <= np.asarray(out[gap])):
                raise ParameterError(f"arm_length ({_show(np.asarray(out['arm_length']))} m) must be larger "
                                     f"than {gap} ({_show(np.asarray(out[gap]))} m): the arm cannot "
                                     "swing that far")
    curve_keys = [k for k in ("curve_offset", "curve_rebound_scale", "curve_compression_scale") if k in out]
    if "damper_curve" not in out:
        if curve_keys:
            raise ParameterError(f"{curve_keys[0]} needs damper_curve, the damper table")
    else:
        if "b2_rebound" in out:
            raise ParameterError("b2_rebound has no meaning with damper_curve: the table replaces b2 v "
                                 "(use curve_rebound_scale)")
        vs, fs = out["damper_curve"]
        j = int(np.clip(np.searchsorted(vs, 0.0) - 1, 0, vs.size - 2))  # segment, extrapolated beyond
        f0 = float(fs[j] + (fs[j + 1] - fs[j]) / (vs[j + 1] - vs[j]) * (0.0 - vs[j]))
        offset = float(out.get("curve_offset", 0.0))
        scale = max(float(np.abs(fs - offset).max()), 1.0)
        if abs(f0 - offset) > 1e-9 * scale:
            raise ParameterError(f"damper_curve minus curve_offset must pass through (0, 0): the table "
                                 f"gives {f0:g} N at 0 m/s, curve_offset is {offset:g} N")
    return out


def curve_arrays(value) -> tuple[np.ndarray, np.ndarray]:
    """A damper table as (velocities, forces): pairs (v, F) or two sequences, checked (a
    :class:`ParameterError` otherwise)."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"damper_curve must be a table of numbers (v, F), got {value!r}") from None
    if arr.ndim == 2 and arr.shape[1] == 2 and arr.shape[0] != 2:
        arr = arr.T
    elif arr.ndim == 2 and arr.shape == (2, 2):
        arr = arr.T  # two pairs (v, F)
    if arr.ndim != 2 or arr.shape[0] != 2 or arr.shape[1] < 2:
        raise ParameterError(f"damper_curve must be at least two pairs (v, F), got shape {np.shape(value)}")
    if not np.all(np.isfinite(arr)):
        raise ParameterError("damper_curve must be finite")
    vs, fs = arr[0].copy(), arr[1].copy()
    if np.any(np.diff(vs) <= 0):
        raise ParameterError("damper_curve velocities must be strictly increasing")
    if np.any(np.diff(fs) < 0):
        raise ParameterError("damper_curve forces must be monotone increasing with velocity")
    return vs, fs


def check_travel(params: Mapping[str, Any], rattle: Mapping[str, float]) -> None:
    """The lower control arm against the travel limits: ``arm_length`` (m) must be larger than
    a given ``rattle_space`` (m; the suspension travel it must swing through), else
    :class:`ParameterError`. ``params`` are the vehicle parameters as given, ``rattle`` the
    travel limits (:data:`models.validity.RATTLE_PARAMETERS`)."""
    arm, space = params.get("arm_length"), rattle.get("rattle_space")
    if arm is None or space is None:
        return
    length = _finite("arm_length", arm)
    if np.any(length <= space):
        raise ParameterError(f"arm_length ({_show(length)} m) must be larger than rattle_space "
                             f"({space:g} m): the arm cannot swing through that travel")
