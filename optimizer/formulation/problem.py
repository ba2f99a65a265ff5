"""The design problem: what is tuned, within which bounds, against which limits.

A validated :class:`optimizer.formulation.spec.ProblemSpec` is resolved here, once, into a
frozen :class:`DesignProblem`: every default filled in, the road parsed (its
harmonics computed, a csv profile read) once, and the nominal design
simulated once. Methods, the driver and the sweeps read it and never change
it; a changed limit is a new problem (:meth:`DesignProblem.with_limits`).
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from qcar.models.control import PASSIVE, SEMI_ACTIVE_PARAMETERS, ControlSpec
from qcar.models.linear import Simulation
from qcar.models.nonlinear import SHARED_PARAMETERS, is_nonlinear, simulate
from qcar.models.road import Road
from qcar.models.scenario import Scenario
from qcar.models.vehicle import VehicleModel

from .elements import with_starts
from .errors import UsageError
from .objectives import (
    CONSTRAINTS,
    DEFAULT_CONSTRAINTS,
    OBJECTIVES,
    applies,
    measure_simulation,
    objective_value,
    parse_objective,
)
from .spec import BOUND_FACTORS, ProblemSpec, default_bounds
from .statistic import DEFAULT_SIGMA, check_measures, exceedance_probability, measures, stationary_road

__all__ = ["BOUND_FACTORS", "DesignProblem", "default_bounds", "resolve"]

#: Every measure an objective or a constraint can use, and the signals they need.
MEASURES = tuple(sorted(set(OBJECTIVES) | {c for c, m in CONSTRAINTS.items() if m.element is None}))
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
        the exact simulator (``record``) or the Lyapunov equation (``stationary``).
    nominal_simulation : Simulation
        The nominal design's exact simulation of the scenario, every output
        signal: the nominal CSV, the collocation's state scales and the plots
        use it, nothing simulates the nominal design again.
    spec : ProblemSpec
        The validated spec the problem was resolved from.
    statistic : {"record", "stationary"}
        What the measures are evaluated on: the scenario's finite record, or
        the stationary response to its ISO 8608 road (see :mod:`optimizer.formulation.statistic`).
    sigma : float
        K of ``K sigma <= limit`` for peak names under the stationary statistic.
    cases : tuple of LoadCase
        Load cases (:mod:`optimizer.formulation.scenarios`), each a complete
        single-scenario problem; empty for one scenario. With cases, the
        fields above are those of the first case.
    aggregate : {"mean", "max"}
        How the cases' objectives combine.
    control : ControlSpec
        The control law (passive by default); a semi-active law's gains are parameters of
        :attr:`base` (``c_sky``, ``c_ground``, ``c_min``, ``c_max``), so they may be tuned.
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
    statistic: str = "record"
    sigma: float = DEFAULT_SIGMA
    cases: tuple = ()
    aggregate: str = "mean"
    control: ControlSpec = PASSIVE

    @property
    def measures(self) -> tuple[str, ...]:
        """Every objective term and constraint name."""
        return tuple(n for n, _ in self.objective) + tuple(self.limits)

    def params_for(self, values: Mapping[str, float]) -> dict[str, float]:
        """Full parameter set with the tuned ``values`` substituted."""
        p = dict(self.base)
        p.update({k: float(v) for k, v in values.items()})
        return p

    @property
    def measure_names(self) -> tuple[str, ...]:
        """Every measure of this car: :data:`MEASURES`, and those of the nonlinear elements it has
        (``airborne_time`` with ``tire_lift_off = 1``)."""
        extra = tuple(c for c, m in CONSTRAINTS.items() if m.element and self.base.get(m.element, 0))
        return MEASURES + extra

    @property
    def lift_off_modelled(self) -> bool:
        """Whether the tyre can leave the road (``tire_lift_off = 1``)."""
        return bool(self.base.get("tire_lift_off", 0))

    @property
    def nonlinear(self) -> bool:
        """Whether the car has a nonlinear element (then every simulation is the event-located
        exact stepper's, :mod:`models.nonlinear`)."""
        return self.control.semi_active or is_nonlinear(
            {k: v for k, v in self.base.items()
             if k != "arm_length" and not (k == "tire_lift_off" and not v)})

    def control_for(self, values: Mapping[str, float]) -> ControlSpec:
        """The control law with the tuned gains among ``values`` (scalars, SI) put in."""
        gains = {k: float(v) for k, v in values.items() if k in SEMI_ACTIVE_PARAMETERS}
        return self.control.replace(**{k: v for k, v in gains.items() if k in self.control.parameters})

    def batch_params(self, designs) -> dict[str, Any]:
        """The parameters of many designs (tuned values, SI) as one batch: an array (N,) per
        parameter, the elements every design shares (a damper table, lift-off) as they are."""
        full = [self.params_for(d) for d in designs]
        return {k: (v if k in SHARED_PARAMETERS else np.array([p[k] for p in full], float))
                for k, v in full[0].items()}

    def simulate(self, values: Mapping[str, Any] | None = None, outputs=None) -> Simulation:
        """Exact simulation of a design (tuned ``values``, scalars or arrays of N designs):
        the linear stepper for a linear car, the event-located one with nonlinear elements."""
        kw = {} if outputs is None else {"outputs": outputs}
        p = dict(self.base)
        p.update(values or {})
        if self.control.semi_active:
            one = all(np.ndim(v) == 0 for v in (values or {}).values())
            # one design: its law records its own gains
            kw["control"] = self.control_for(values or {}) if one else self.control
        return simulate(self.model, p, self.scenario, **kw)

    def evaluate(self, values: Mapping[str, float]) -> dict[str, float]:
        """Measures of a design (objective terms and constraints): exact
        simulation of the record, or the numpy Lyapunov of ``models.stationary``."""
        if self.statistic == "stationary":
            road = stationary_road(self.scenario)
            vals = measures(self.model, self.params_for(values), road.road_class, self.scenario.speed,
                            self.sigma, MEASURES)
            return {k: float(v[0]) for k, v in vals.items()}
        return measure_simulation(self.simulate(values, MEASURED_SIGNALS), self.measure_names)

    def statistic_record(self) -> dict[str, Any]:
        """JSON-ready description of the statistic (K and its exceedance for stationary)."""
        if self.statistic != "stationary":
            return {"name": "record", "duration_s": self.scenario.duration_s}
        return {"name": "stationary", "sigma": self.sigma,
                "exceedance_probability": exceedance_probability(self.sigma),
                "road_class": stationary_road(self.scenario).road_class,
                "speed_m_s": self.scenario.speed}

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


def resolve(spec: ProblemSpec, default_constraints: tuple[str, ...] = DEFAULT_CONSTRAINTS,
            bound: bool = False) -> DesignProblem:
    """Validate ``spec`` and resolve every default into a :class:`DesignProblem`.

    The default constraints that apply to the model take the nominal design's
    own value on the same scenario; user limits are absolute.

    ``bound``: the caller solves ``--control active-bound`` (:mod:`optimizer.optimization.bound`:
    ``qcar optimize`` and :func:`qcar.optimize`), or tunes a semi-active law's gains; elsewhere
    (fronts, studies) both are refused.

    Raises
    ------
    UsageError, ParameterError, ScenarioError, RoadError
        From :meth:`optimizer.formulation.spec.ProblemSpec.validate`.
    """
    spec = spec.validate()
    if spec.control.law == "active-bound" and not bound:
        raise UsageError("--control active-bound: qcar pareto and studies do not sweep the bound in this "
                         "version; run qcar optimize --control active-bound:force_max=N for each force")
    if spec.control.semi_active and not bound:
        raise UsageError(f"--control {spec.control.law}: qcar pareto and studies do not tune a semi-active "
                         f"law in this version; tune the law with qcar optimize --control {spec.control.law}")
    if not (spec.control.passive or spec.control.semi_active or spec.control.law == "active-bound"):
        # the bound: optimization.bound; a semi-active law's gains: tuned by shooting
        raise UsageError(f"--control {spec.control.law}: qcar optimize tunes passive cars, semi-active "
                         "laws and the active bound in this version; simulate a controlled car with "
                         "qcar simulate --control")
    if spec.scenarios is not None:
        return _with_cases(spec, default_constraints)
    mdl = spec.vehicle()
    base = with_starts(mdl.car_params(spec.parameters), spec.design)
    base.update(spec.control.vehicle_parameters())  # a semi-active law's gains: parameters too
    scenario = spec.make_scenario()
    road = scenario.make_road()
    terms = parse_objective(spec.objective)
    active = [c for c in default_constraints if applies(c, mdl)]
    if spec.statistic == "stationary":  # its road is checked by validate()
        check_measures([n for n, _ in terms] + [*active, *spec.limits], mdl, base)
    law = {"control": spec.control} if spec.control.semi_active else {}
    nominal_sim = simulate(mdl, base, scenario, **law)
    prob = DesignProblem(model=mdl, base=base, scenario=scenario, road=road,
                         objective_spec=spec.objective, objective=terms,
                         design=spec.design, bounds=dict(spec.bounds), limits={}, limit_source={},
                         nominal_simulation=nominal_sim, spec=spec, statistic=spec.statistic,
                         sigma=spec.sigma,
                         control=spec.control if spec.control.semi_active else PASSIVE)
    if spec.statistic == "stationary":
        nominal = prob.evaluate({})
    else:
        nominal = measure_simulation(nominal_sim, prob.measure_names)
    bad = [n for n, v in nominal.items() if not math.isfinite(v)]
    if bad:  # an overflow (e.g. kt = 1e300): nothing to optimise from, and nothing is written
        from .errors import NonFiniteResult

        raise NonFiniteResult(f"the starting design's {bad[0]} is not finite (the response "
                              "overflowed or is undefined for these inputs); nothing written")
    own = nominal
    if spec.control.semi_active:
        # a law is held to the passive nominal car's peaks (b2 as given), like a passive optimum
        # of the same car: the designs compare under the same limits
        passive = {k: v for k, v in base.items() if k not in spec.control.vehicle_parameters()}
        own = measure_simulation(simulate(mdl, passive, scenario, MEASURED_SIGNALS), prob.measure_names)
    limits: dict[str, float] = {}
    source: dict[str, str] = {}
    for c in dict.fromkeys([*active, *spec.limits]):
        if c in spec.limits:
            limits[c], source[c] = spec.limits[c], "user"
        else:
            limits[c], source[c] = own[c], "nominal"
    return replace(prob, nominal=nominal, limits=limits, limit_source=source)


def _with_cases(spec: ProblemSpec, default_constraints: tuple[str, ...]) -> DesignProblem:
    """A problem over load cases: one complete single-scenario problem per case."""
    from qcar.models.parameters import ParameterError
    from qcar.models.road import RoadError
    from qcar.models.scenario import ScenarioError

    from .errors import UsageError
    from .scenarios import FIELDS, LoadCase, case_name

    base_sc = spec.make_scenario().to_dict()
    cases = []
    for i, e in enumerate(spec.scenarios, 1):
        name = case_name(e, i)
        label = f"scenario {i} ({name})"
        over = dict(e.get("parameters") or {})  # numbers, no design variable: checked by validate()
        try:
            sub_spec = replace(
                spec, scenarios=None, aggregate="mean",
                scenario={**base_sc, **{k: e[k] for k in FIELDS if k in e}},
                parameters={**spec.parameters, **over},
                limits={**spec.limits, **(e.get("limits") or {})})
            sub = resolve(sub_spec, default_constraints)
        except (UsageError, ParameterError, RoadError, ScenarioError, TypeError) as exc:
            raise UsageError(f"{label}: {exc}") from None
        cases.append(LoadCase(name, float(e.get("weight", 1.0)), sub, over))
    names = [c.name for c in cases]
    if len(set(names)) != len(names):
        raise UsageError("two scenarios have the same name; give each a distinct name")
    return replace(cases[0].problem, cases=tuple(cases), aggregate=spec.aggregate, spec=spec)

