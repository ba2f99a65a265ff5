"""The design problem: what is tuned, within which bounds, against which limits.

A validated :class:`optimizer.spec.ProblemSpec` is resolved here, once, into a
frozen :class:`DesignProblem`: every default filled in, the road parsed (its
harmonics computed, a csv profile read) once, and the nominal design
simulated once. Methods, the driver and the sweeps read it and never change
it; a changed limit is a new problem (:meth:`DesignProblem.with_limits`).
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

from qcar.models.road import Road
from qcar.models.scenario import Scenario
from qcar.models.simulate import Simulation, simulate
from qcar.models.vehicle import DEFAULT_MODEL, VehicleModel

from .objectives import (
    CONSTRAINTS,
    DEFAULT_CONSTRAINTS,
    OBJECTIVES,
    applies,
    measure_simulation,
    objective_value,
    parse_objective,
)
from .spec import BOUND_FACTORS, ProblemSpec

__all__ = ["BOUND_FACTORS", "DesignProblem", "build_problem", "resolve"]

#: Every measure an objective or a constraint can use, and the signals they need.
MEASURES = tuple(sorted(set(OBJECTIVES) | set(CONSTRAINTS)))
MEASURED_SIGNALS = ("seat_acc", "seat_defl", "susp_defl", "tire_force")


@dataclass(frozen=True)
class DesignProblem:
    """A fully resolved design problem (every default filled in); never changed.

    Attributes
    ----------
    model : VehicleModel
        The vehicle.
    base : dict
        Nominal vehicle parameters (SI), the starting design.
    scenario : Scenario
        Road, speed, duration and sampling.
    road : Road
        The scenario's road, parsed once.
    objective_spec : str
        The objective as given (``wrms``, ``weighted:...``).
    objective : tuple of (name, weight)
        Parsed objective terms.
    design : tuple of str
        Tuned parameters.
    bounds : dict
        ``name -> (lo, hi)`` in SI units.
    limits : dict
        ``constraint -> limit`` (m, or the dimensionless tyre-load ratio).
    limit_source : dict
        ``constraint -> "nominal" | "user" | "sweep"``.
    nominal : dict
        Every objective and constraint measure of the nominal design, from
        the exact simulator.
    nominal_simulation : Simulation
        That simulation, every output signal: the nominal CSV, the
        collocation's state scales and the plots use it, nothing simulates
        the nominal design again.
    spec : ProblemSpec
        The validated spec the problem was resolved from.
    """

    model: VehicleModel
    base: dict[str, float]
    scenario: Scenario
    road: Road
    objective_spec: str
    objective: tuple[tuple[str, float], ...]
    design: tuple[str, ...]
    bounds: dict[str, tuple[float, float]]
    limits: dict[str, float]
    limit_source: dict[str, str]
    nominal: dict[str, float] = field(default_factory=dict)
    nominal_simulation: Simulation | None = field(default=None, repr=False, compare=False)
    spec: ProblemSpec | None = field(default=None, repr=False, compare=False)

    @property
    def measures(self) -> tuple[str, ...]:
        """Every objective term and constraint name."""
        return tuple(n for n, _ in self.objective) + tuple(self.limits)

    def params_for(self, values: Mapping[str, float]) -> dict[str, float]:
        """Full parameter set with the tuned ``values`` substituted."""
        p = dict(self.base)
        p.update({k: float(v) for k, v in values.items()})
        return p

    def simulate(self, values: Mapping[str, Any] | None = None, outputs=None) -> Simulation:
        """Exact simulation of a design (tuned ``values``, scalars or arrays of N designs)."""
        kw = {} if outputs is None else {"outputs": outputs}
        p = dict(self.base)
        p.update(values or {})
        return simulate(self.model, p, self.scenario, **kw)

    def evaluate(self, values: Mapping[str, float]) -> dict[str, float]:
        """Exact-simulator measures of a design (objective terms and constraints)."""
        return measure_simulation(self.simulate(values, MEASURED_SIGNALS), MEASURES)

    def objective_value(self, vals: Mapping[str, float]) -> float:
        """The (weighted) objective from measure values ``vals``."""
        return float(objective_value(self.objective, vals))

    def with_limits(self, limits: Mapping[str, float],
                    sources: Mapping[str, str] | None = None) -> DesignProblem:
        """A copy with ``limits`` (and their ``sources``) set; this problem is unchanged."""
        lim = {**self.limits, **{k: float(v) for k, v in limits.items()}}
        src = {**self.limit_source, **(sources or {})}
        for c in lim:
            src.setdefault(c, "user")
        return replace(self, limits=lim, limit_source=src)


def resolve(spec: ProblemSpec, default_constraints: tuple[str, ...] = DEFAULT_CONSTRAINTS) -> DesignProblem:
    """Validate ``spec`` and resolve every default into a :class:`DesignProblem`.

    The default constraints that apply to the model take the nominal design's
    own value on the same scenario; user limits are absolute.

    Raises
    ------
    UsageError, ParameterError, ScenarioError, RoadError
        From :meth:`optimizer.spec.ProblemSpec.validate`.
    """
    spec = spec.validate()
    mdl = spec.vehicle()
    base = mdl.params(spec.parameters)
    scenario = spec.make_scenario()
    road = scenario.make_road()
    nominal_sim = simulate(mdl, base, scenario)
    nominal = measure_simulation(nominal_sim, MEASURES)
    limits: dict[str, float] = {}
    source: dict[str, str] = {}
    for c in dict.fromkeys([*(c for c in default_constraints if applies(c, mdl)), *spec.limits]):
        if c in spec.limits:
            limits[c], source[c] = spec.limits[c], "user"
        else:
            limits[c], source[c] = nominal[c], "nominal"
    return DesignProblem(model=mdl, base=base, scenario=scenario, road=road,
                         objective_spec=spec.objective, objective=parse_objective(spec.objective),
                         design=spec.design, bounds=dict(spec.bounds), limits=limits,
                         limit_source=source, nominal=nominal, nominal_simulation=nominal_sim,
                         spec=spec)


def build_problem(model: str | VehicleModel = DEFAULT_MODEL, parameters: Mapping[str, Any] | None = None,
                  scenario: Scenario | None = None, objective: str = "wrms",
                  design: tuple[str, ...] | list[str] | str | None = None,
                  bounds: Mapping[str, Any] | None = None,
                  limits: Mapping[str, Any] | None = None,
                  default_constraints: tuple[str, ...] = DEFAULT_CONSTRAINTS) -> DesignProblem:
    """Validate the options and resolve every default (keyword form of :func:`resolve`).

    Parameters
    ----------
    model : str or VehicleModel
        A model or its name (:data:`models.vehicle.MODELS`); default the paper's car.
    parameters : mapping, optional
        Vehicle parameter overrides (SI) of the starting design.
    scenario : Scenario, optional
        Default: the paper's (40 km/h, 4 s, ISO 8608 C, seed 1).
    objective : str
        ``wrms`` (default), ``vdv``, ``rms``, ``tire-load`` or
        ``weighted:wrms=1,tire-load=0.001``.
    design : sequence or comma-separated str, optional
        Tuned parameters; default the model's :attr:`~models.vehicle.VehicleModel.tunable`.
    bounds : mapping, optional
        ``name -> (lo, hi)`` (SI) or ``"LO:HI"``; default 0.5x-2x nominal.
    limits : mapping, optional
        ``constraint -> value``: absolute limits. Default constraints take
        the nominal design's own value on the same scenario.

    Raises
    ------
    UsageError
        On an unknown name, bounds with LO >= HI or a non-positive limit.
    """
    name = model.name if isinstance(model, VehicleModel) else model
    spec = ProblemSpec(model=name, parameters=dict(parameters or {}), scenario=scenario or {},
                       objective=objective, design=design, bounds=dict(bounds or {}),
                       limits=dict(limits or {}))
    return resolve(spec, default_constraints)
