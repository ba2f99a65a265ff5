"""The nonlinear elements as design variables: which may be tuned, their default boxes, the rules.

The elements themselves (dual-rate dampers, the damper table, bump stops, tyre lift-off, the
lower control arm) are parameters of the one model definition (``models/vehicle.py``); here is
what a design optimisation may do with them:

* ``b1_rebound``, ``b2_rebound`` (N s/m): default box 0.5x-2x the *compression* rate's starting
  value (``b1``/``b2``), the same box as the compression rate's; absent, they start equal to it
  (the linear car).
* ``stop_gap_compression``, ``stop_gap_rebound`` (m): 5-100 mm; ``stop_k`` (N/m): 1e4-1e6. A stop
  is tuned only where it is fitted (a gap and ``stop_k`` among the parameters).
* ``curve_rebound_scale``, ``curve_compression_scale`` (-): 0.5-2, only with a damper table;
  with a table, ``b2`` and ``b2_rebound`` are not design variables (the table replaces ``b2 v``).
* ``tire_lift_off`` (a switch) and ``arm_length`` (kinematics only) are never design variables.
"""
from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from qcar.models.vehicle import VehicleModel

from .errors import UsageError

#: The nonlinear elements' parameters a design optimisation may tune, in order.
NONLINEAR_DESIGN: tuple[str, ...] = (
    "b1_rebound", "b2_rebound", "stop_gap_compression", "stop_gap_rebound", "stop_k",
    "curve_rebound_scale", "curve_compression_scale")

#: Nonlinear parameters that are never design variables, and why (the error's reason).
NOT_DESIGN: dict[str, str] = {
    "tire_lift_off": "it says whether the tyre can leave the road (0 or 1), a property of the model",
    "arm_length": "it sets the arm's kinematics (its angle signals), not the car's dynamics",
    "curve_offset": "it is the measured gas force of the damper table",
    "damper_curve": "it is a measured table (tune curve_rebound_scale and curve_compression_scale)",
}

#: Fixed default boxes (SI) of the nonlinear design variables that are not a rebound rate.
FIXED_BOXES: dict[str, tuple[float, float]] = {
    "stop_gap_compression": (0.005, 0.100), "stop_gap_rebound": (0.005, 0.100),
    "stop_k": (1e4, 1e6),
    "curve_rebound_scale": (0.5, 2.0), "curve_compression_scale": (0.5, 2.0),
}

#: The compression rate a rebound rate starts from.
COMPRESSION_RATE = {"b1_rebound": "b1", "b2_rebound": "b2"}


def design_names(model: VehicleModel) -> tuple[str, ...]:
    """Every name ``--design`` may give for ``model``: its tunable parameters, then the
    nonlinear ones it has (no ``b1_rebound`` without a seat)."""
    return model.tunable + tuple(n for n in NONLINEAR_DESIGN if model.seat_elements or n != "b1_rebound")


def default_design(model: VehicleModel, params: Mapping[str, Any]) -> tuple[str, ...]:
    """The design variables when none are named: the model's tunable parameters, without ``b2``
    for a car with a damper table (the table replaces ``b2 v``)."""
    if "damper_curve" in params:
        return tuple(n for n in model.tunable if n != "b2")
    return model.tunable


def is_nonlinear_design(name: str) -> bool:
    """Whether ``name`` is a nonlinear element's design variable."""
    return name in NONLINEAR_DESIGN


def check_design(model: VehicleModel, params: Mapping[str, Any], design: tuple[str, ...]) -> None:
    """The cross-field rules of nonlinear design variables (one :class:`UsageError` each).

    ``params`` are the starting parameters as given (linear and nonlinear).
    """
    curve = "damper_curve" in params
    for n in design:
        if curve and n in ("b2", "b2_rebound"):
            raise UsageError(f"{n} is not a design variable with a damper curve: the measured table "
                             "replaces b2 v; tune curve_rebound_scale and curve_compression_scale")
        if n.startswith("curve_") and not curve:
            raise UsageError(f"design variable {n} needs a damper curve (--damper-curve or "
                             "[damper] curve)")
        if n.startswith("stop_"):
            gaps = [g for g in ("stop_gap_compression", "stop_gap_rebound") if g in params]
            if "stop_k" not in params or not gaps:
                raise UsageError(f"design variable {n} needs a fitted bump stop: give stop_k and "
                                 "stop_gap_compression or stop_gap_rebound among the parameters")
            if n.startswith("stop_gap") and n not in params:
                raise UsageError(f"design variable {n} needs that stop fitted: give {n} among the "
                                 "parameters")


def not_design_reason(name: str) -> str | None:
    """Why ``name`` is never a design variable (None if it may be one)."""
    return NOT_DESIGN.get(name)


def start_value(base: Mapping[str, Any], name: str) -> float:
    """The starting value (SI) of design variable ``name``: the parameter's own, or, for a
    rebound rate not given, its compression rate's (the linear car), for a table's scale 1."""
    if name in base:
        return float(base[name])
    if name in COMPRESSION_RATE:
        return float(base[COMPRESSION_RATE[name]])
    return 1.0  # a damper table's scale not given: the table as measured


def default_box(model: VehicleModel, base: Mapping[str, Any], name: str,
                factors: tuple[float, float]) -> tuple[float, float]:
    """The default box (SI) of nonlinear design variable ``name``: a rebound rate the box of
    its compression rate (``factors`` times its starting value, or [0, 2x the model's nominal]
    for 0); the others :data:`FIXED_BOXES`."""
    if name in COMPRESSION_RATE:
        comp = COMPRESSION_RATE[name]
        value = float(base.get(comp, model.nominal[comp]))
        if value > 0:
            return factors[0] * value, factors[1] * value
        return 0.0, factors[1] * float(model.nominal[comp])
    return FIXED_BOXES[name]


def with_starts(base: Mapping[str, Any], design: tuple[str, ...]) -> dict[str, Any]:
    """``base`` with every nonlinear design variable's starting value filled in (a rebound
    rate not given starts at its compression rate), so that every design of the problem has
    the same parameters and the elements tuned exist in its nominal design."""
    out = dict(base)
    for n in design:
        if is_nonlinear_design(n) and n not in out:
            out[n] = start_value(out, n)
    return out
