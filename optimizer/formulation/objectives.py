"""Objectives and constraints of the design problem, defined once.

Each is a reduction of one signal over the evaluated window 0 <= t <= T:

* objectives: ``(c int s^p dt)^(1/p)`` with ``c = 1/T`` (r.m.s., p = 2) or
  ``c = 1`` (VDV, p = 4);
* constraints: the peak ``max |s|`` or the r.m.s. of a signal, divided by a
  normaliser (the static wheel load for tyre load), or the one-sided peak
  ``max s`` (``lift_off``: the tyre force on its unloading side, +W of static
  load lifts the tyre off the road).

The same table serves the collocation transcription (symbolic signals at
collocation points) and the exact re-simulation (sampled signals).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import UsageError


@dataclass(frozen=True)
class Measure:
    """One reduction of one signal (see the module docstring)."""

    name: str
    signal: str        # name in models.vehicle.OUTPUTS or "seat_wacc"
    power: int         # 2 for r.m.s., 4 for VDV; 0 for a peak
    per_time: bool     # divide the integral by T
    unit: str
    metric: str        # the flattened metrics.json column it equals
    per_static_load: bool = False
    help: str = ""
    one_sided: bool = False  # a peak of +s only (max s), not of |s|
    #: the nonlinear element whose parameter must be set (non-zero) for the measure to exist
    element: str | None = None
    #: ``(group, key)`` of the exact simulator's counts that give the measure (event-located)
    count: tuple[str, str] | None = None

    def peak(self, y):
        """The peak of a sampled signal: ``max s`` when one-sided, else ``max |s|``."""
        return np.max(y, axis=-1) if self.one_sided else np.max(np.abs(y), axis=-1)

    def from_samples(self, y: np.ndarray, dt: float, static_load: float = 1.0) -> float:
        """Value of the measure on a sampled signal (trapezoidal integral)."""
        y = np.asarray(y, dtype=float)
        if self.per_static_load:
            y = y / static_load
        if self.power == 0:
            return float(self.peak(y))
        yp = y ** self.power
        integral = dt * (yp.sum() - 0.5 * (yp[0] + yp[-1]))
        if self.per_time:
            integral /= dt * (y.size - 1)
        return float(integral ** (1.0 / self.power))


OBJECTIVES: dict[str, Measure] = {m.name: m for m in (
    Measure("wrms", "seat_wacc", 2, True, "m/s^2", "seat_wrms",
            help="ISO 2631-1 Wk-weighted r.m.s. seat acceleration"),
    Measure("vdv", "seat_wacc", 4, False, "m/s^1.75", "seat_vdv",
            help="ISO 2631-1 vibration dose value of the seat"),
    Measure("rms", "seat_acc", 2, True, "m/s^2", "seat_acc_rms",
            help="unweighted r.m.s. seat acceleration"),
    Measure("tire-load", "tire_force", 2, True, "N", "tire_load_rms",
            help="r.m.s. dynamic tyre force"),
)}

CONSTRAINTS: dict[str, Measure] = {m.name: m for m in (
    Measure("susp_defl", "susp_defl", 0, False, "m", "suspension_defl_max",
            help="peak |x2 - x3|, rattle space"),
    Measure("seat_defl", "seat_defl", 0, False, "m", "seat_suspension_defl_max",
            help="peak |x1 - x2|"),
    Measure("tire_load", "tire_force", 0, False, "-", "tire_load_ratio_max", True,
            help="peak |dynamic tyre force| / static wheel load (road holding)"),
    # the model's tyre force kt (x3 - xr) + bt (x3' - xr') acts -f on the wheel: the road
    # pushes with W - f, so the tyre leaves the road where f reaches +W (not -W)
    Measure("lift_off", "tire_force", 0, False, "-", "tire_lift_off_ratio", True,
            help="peak unloading dynamic tyre force max(f) / static wheel load (1 = the tyre "
                 "leaves the road)", one_sided=True),
    # with tire_lift_off = 1 the tyre leaves the road instead of pulling it down: the time off
    # it, exact from the located events (models.nonlinear counts); the collocation integrates
    # the smoothed airborne indicator
    Measure("airborne_time", "tire_airborne", 1, False, "s", "tire_airborne_s",
            help="time the tyre is off the road (tire_lift_off = 1 only)",
            element="tire_lift_off", count=("tire", "airborne_s")),
    Measure("susp_defl_rms", "susp_defl", 2, True, "m", "suspension_defl_rms",
            help="r.m.s. x2 - x3"),
    Measure("seat_defl_rms", "seat_defl", 2, True, "m", "seat_suspension_defl_rms",
            help="r.m.s. x1 - x2"),
    Measure("tire_load_rms", "tire_force", 2, True, "-", "tire_load_rms_ratio", True,
            help="r.m.s. dynamic tyre force / static wheel load"),
)}

#: Constraints applied by default in ``qcar optimize`` (peaks), where they apply.
DEFAULT_CONSTRAINTS = ("susp_defl", "seat_defl", "tire_load")


def applies(constraint: str, model) -> bool:
    """Whether ``constraint`` can limit ``model``: its signal is one the model
    declares in :attr:`models.vehicle.VehicleModel.constraints`."""
    return CONSTRAINTS[constraint].signal in model.constraints


def check_constraint(constraint: str, model, what: str = "limit", params=None) -> None:
    """:class:`UsageError` for an unknown constraint or one that ``model`` does not have.

    ``what`` names the setting in the message (``limit``, ``trade-off``); ``params`` are the
    car's parameters (a measure of a nonlinear element needs it set; with ``tire_lift_off = 1``
    the linear car's one-sided ``lift_off`` limit does not apply).
    """
    from .errors import suggest

    if constraint not in CONSTRAINTS:
        raise UsageError(f"unknown {what} '{constraint}'{suggest(constraint, CONSTRAINTS)}")
    m = CONSTRAINTS[constraint]
    lift = bool((params or {}).get("tire_lift_off", 0))
    if m.element is not None:
        if not (params or {}).get(m.element, 0):
            raise UsageError(f"{what} '{constraint}' needs {m.element} = 1 (the tyre can leave the road)")
        return
    if constraint == "lift_off" and lift:
        raise UsageError(f"{what} 'lift_off' does not apply with tire_lift_off = 1: lift-off is "
                         "modelled (the tyre leaves the road instead of pulling it down); bound the "
                         "time off the road with airborne_time (s)")
    if not applies(constraint, model):
        ok = ", ".join(c for c in CONSTRAINTS if applies(c, model))
        raise UsageError(f"{what} '{constraint}' does not apply to the {model.name} model "
                         f"({model.title}; it has {ok})")


def parse_objective(spec: str) -> tuple[tuple[str, float], ...]:
    """``"wrms"`` or ``"weighted:wrms=1,tire-load=0.001"`` to (name, weight) pairs.

    Raises
    ------
    UsageError
        For an unknown name or a bad or negative weight.
    """
    spec = spec.strip()
    known = ", ".join(OBJECTIVES)
    if spec in OBJECTIVES:
        return ((spec, 1.0),)
    kind, sep, rest = spec.partition(":")
    if kind != "weighted" or not sep:
        raise UsageError(f"unknown objective '{spec}' (known: {known}, weighted:NAME=W,...)")
    terms = []
    for item in rest.split(","):
        name, eq, w = item.partition("=")
        name = name.strip()
        if name not in OBJECTIVES:
            raise UsageError(f"unknown objective '{name}' in '{spec}' (known: {known})")
        if name in dict(terms):  # summed or the last one? neither: say it once
            raise UsageError(f"objective '{spec}': {name} is given twice; give each term once")
        try:
            weight = float(w) if eq else math.nan
        except ValueError:
            weight = math.nan
        if not (math.isfinite(weight) and weight >= 0):
            raise UsageError(f"objective '{spec}': weight of {name} must be a number >= 0")
        terms.append((name, weight))
    if not any(w > 0 for _, w in terms):
        raise UsageError(f"objective '{spec}': at least one weight must be > 0")
    return tuple(terms)


def objective_value(terms, values):
    """Weighted sum of objective measures (``values`` by measure name): the one
    definition, for floats, arrays and CasADi symbols alike."""
    return sum(w * values[name] for name, w in terms)


def measure_simulation(sim, names, index: int = 0) -> dict[str, float]:
    """Measures ``names`` (objectives or constraints) of design ``index`` of ``sim``."""
    table = {**OBJECTIVES, **CONSTRAINTS}
    out = {}
    for name in names:
        m = table[name]
        if m.count is not None:
            out[name] = float(counted(sim, m)[index])
            continue
        out[name] = m.from_samples(sim.signals[m.signal][index], sim.scenario.dt,
                                   float(sim.static_load[index]))
    return out


def counted(sim, m: Measure) -> np.ndarray:
    """A counted measure (``m.count``) of every design of ``sim``, from the event-located exact
    simulator's counts (0 for a design without the element)."""
    group, key = m.count
    counts = getattr(sim, "counts", None) or {}
    n = next(iter(sim.signals.values())).shape[0]
    if group not in counts:
        return np.zeros(n)
    return np.asarray(counts[group][key], float).reshape(n)
