"""The problem specification: what a user asks for, before anything is resolved.

The command line, ``--config`` TOML files, study files and the Python API all
build a :class:`ProblemSpec` and check it with the one
:meth:`ProblemSpec.validate`, so that they accept and reject the same things
with the same messages. A validated spec is then resolved into a frozen
:class:`optimizer.formulation.problem.DesignProblem` (defaults filled in, the road parsed,
the nominal design simulated).

Adding a key
------------
A key is declared once, as a field of :class:`ProblemSpec` made with
:func:`key` (its default, help text and where it is valid), and checked in
one place, :meth:`ProblemSpec.validate`. The TOML key lists, the study's
``[optimize]`` table and the recorded spec all follow from the fields.
"""
from __future__ import annotations

import math
import numbers
import os
import stat
import sys
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from qcar.models import control as control_laws
from qcar.models.nonlinear import is_nonlinear as _names_nonlinear
from qcar.models.parameters import ParameterError
from qcar.models.road import RoadError
from qcar.models.scenario import Scenario, ScenarioError
from qcar.models.vehicle import DEFAULT_MODEL, MODELS, VehicleModel

from .elements import (
    check_design,
    default_box,
    default_design,
    design_names,
    is_nonlinear_design,
    not_design_reason,
)
from .errors import UsageError, suggest
from .objectives import check_constraint, parse_objective
from .scenarios import check_aggregate, check_entries
from .statistic import DEFAULT_SIGMA, check_sigma, check_statistic, stationary_road

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

#: Methods of the record statistic (``--method``), the first the default. Classes in
#: :mod:`optimizer.solvers.methods`; a new method adds its name here.
RECORD_METHODS = ("collocation", "shooting")
#: Default box (N s/m) of a semi-active law's gains as design variables.
GAIN_BOX = (0.0, 10_000.0)
#: The stationary statistic's one method, its Lyapunov NLP.
STATIONARY_METHOD = "lyapunov"
#: Every solution method by name.
METHODS = (*RECORD_METHODS, STATIONARY_METHOD)
#: Unseen seeds of ``qcar optimize`` by default (``--validate K``, 0 = off).
DEFAULT_SEEDS = 10
#: At most this many validation seeds (each is one simulation of two designs).
MAX_SEEDS = 1000


def solving_method(method: Any, statistic: str = "record", cases: bool = False) -> str:
    """The method that solves a problem: ``method`` as asked (None: the default) for ``statistic``.

    The one rule of the method name, used by :meth:`ProblemSpec.validate` and the
    driver (:func:`optimizer.optimization.driver.optimize`): the record statistic takes one of
    :data:`RECORD_METHODS` (default the first); the stationary statistic is solved by
    :data:`STATIONARY_METHOD` only, so another method there is an error, never
    ignored; load cases (``cases``) are one NLP, so not ``shooting``.
    """
    if method is not None and not isinstance(method, str):
        raise UsageError(f"method must be a string, got {describe(method)}")
    if statistic == "stationary":
        if method not in (None, STATIONARY_METHOD):
            raise UsageError("--method applies to --statistic record only; the stationary statistic is "
                             "solved by its Lyapunov NLP")
        return STATIONARY_METHOD
    if method is None:
        return RECORD_METHODS[0]
    if method == STATIONARY_METHOD:
        raise UsageError(f"--method {STATIONARY_METHOD} solves --statistic stationary only")
    if method not in RECORD_METHODS:
        raise UsageError(f"unknown method '{method}'{suggest(method, METHODS)}")
    if cases and method != RECORD_METHODS[0]:
        raise UsageError(f"--method {method} takes one scenario; load cases are solved by one "
                         "collocation NLP (record) or one Lyapunov NLP (stationary)")
    return method

#: Fields of ``[scenario]`` (:class:`models.scenario.Scenario`), in order.
SCENARIO_FIELDS = ("road", "speed_kmh", "duration_s", "seed", "dt", "lead_in_s")

#: Keys of ``[grid]``: collocation intervals per second and Radau degree.
GRID_FIELDS = ("intervals_per_s", "degree")
GRID_RATE_RANGE = (1.0, 2000.0)
DEGREE_RANGE = (1, 9)

#: Default bounds as multiples of the nominal value. A design variable whose
#: starting value is 0 (``--set b2=0``) gets [0, 2x the model's own nominal
#: value] instead (e.g. b2 in [0, 3100] N s/m), so that its bounds never collapse.
BOUND_FACTORS = (0.5, 2.0)


def default_bounds(model: VehicleModel, name: str, value: float) -> tuple[float, float]:
    """Default bounds (SI) of design variable ``name`` starting at ``value``:
    :data:`BOUND_FACTORS` times ``value``, or [0, 2x the model's nominal] for 0."""
    if value > 0:
        return BOUND_FACTORS[0] * value, BOUND_FACTORS[1] * value
    return 0.0, BOUND_FACTORS[1] * float(model.nominal[name])


def key(default: Any, help: str, *, table: tuple[str, ...] | None = None, study: bool = True,
        file: bool = True) -> Any:
    """A :class:`ProblemSpec` field: its default, what it means and where it is valid.

    Parameters
    ----------
    default : value or callable
        The default; a callable (``dict``) is a default factory.
    help : str
        One line for documentation and error messages.
    table : tuple of str, optional
        For a TOML table, the keys it may hold (None: any key; checked by
        :meth:`ProblemSpec.validate`).
    study : bool
        Whether a study's ``[optimize]`` table may set it (the study's own
        top-level keys give the model, scenario and parameters).
    file : bool
        Whether it is a key of a ``--config`` file at all (False: a setting of the
        run, given by the command line or the Python API only).
    """
    meta = {"help": help, "table": table, "study": study and file, "file": file}
    if callable(default):
        return field(default_factory=default, metadata=meta)
    return field(default=default, metadata=meta)


@dataclass
class ProblemSpec:
    """A design problem as asked for: names and plain values, SI units.

    Build one from any front end (:meth:`from_mapping` for TOML tables, the
    keyword arguments for the Python API, :func:`optimizer.commands.optimize.spec_from_args`
    for the command line), then call :meth:`validate`.
    """

    model: str = key(DEFAULT_MODEL, "vehicle model name (models.vehicle.MODELS)", study=False)
    parameters: dict[str, Any] = key(dict, "vehicle parameter overrides of the starting design (SI)",
                                     study=False)
    scenario: dict[str, Any] | Scenario = key(
        dict, "scenario fields: road, speed_kmh (km/h), duration_s (s), seed, dt (s), lead_in_s (s)",
        table=SCENARIO_FIELDS, study=False)
    objective: str = key("wrms", "wrms | vdv | rms | tire-load | weighted:NAME=W,...")
    design: tuple[str, ...] | None = key(None, "tuned parameters (default: the model's tunable ones)")
    bounds: dict[str, Any] = key(dict, "name = [lo, hi] (SI) of a design variable; "
                                       "default 0.5x-2x nominal")
    limits: dict[str, Any] = key(dict, "constraint = absolute limit; default: the nominal "
                                       "design's own peaks")
    method: str | None = key(None, "collocation (default) | shooting (record); the stationary "
                                   "statistic's own lyapunov")
    statistic: str = key("record", "record (the scenario's finite record) | stationary (Lyapunov, "
                                   "ISO 8608 roads)")
    sigma: float | None = key(None, f"K of the stationary K sigma <= limit of peak names (stationary "
                                    f"only; default {DEFAULT_SIGMA:g})")
    scenarios: list | None = key(None, "[[scenarios]] load cases (optimizer.formulation.scenarios)")
    aggregate: str = key("mean", "mean | max of the load cases' objectives")
    grid: dict[str, Any] = key(dict, "collocation grid: intervals_per_s (1/s), degree",
                               table=GRID_FIELDS, study=False)
    control: Any = key("passive", "the suspension's control law: passive | skyhook:c_sky=..,c_min=..,"
                                  "c_max=.. | groundhook:.. | hybrid:.. | lqr:w_susp=..,w_tire=..,"
                                  "w_force=..[,force_max=..] | active-bound:force_max=..[,rate_max=..] | "
                                  "semi-active-bound:c_min=..,c_max=.. (models.control)")
    # the run's settings, not keys of a file: the command line and the Python API set them
    rattle: dict[str, Any] = key(dict, "travel limits to check (m): rattle_space, seat_rattle_space; "
                                       "given among the parameters, which validate() splits", file=False)
    start: dict[str, Any] | None = key(None, "the parameters of a start design (qcar optimize --start); "
                                             "validated: its design variables' values", file=False)
    start_file: str = key("", "the start design's file, named in messages and in optimum.json",
                          file=False)
    global_phase: bool | None = key(None, "run the global phase (None: global_plan's default)",
                                    file=False)
    starts: int | None = key(None, "local solves of the global phase (None: its default)", file=False)
    validation_seeds: int | None = key(None, f"unseen road seeds of a record optimum (None: "
                                             f"{DEFAULT_SEEDS}; stationary: none)", file=False)

    # ----------------------------------------------------------------- building
    @classmethod
    def keys(cls, study: bool = False) -> tuple[str, ...]:
        """Every key of a config file (``study=True``: of a study's ``[optimize]`` table)."""
        return tuple(f.name for f in fields(cls)
                     if f.metadata["file"] and (f.metadata["study"] or not study))

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], where: str = "", study: bool = False) -> ProblemSpec:
        """A spec from a TOML table; an unknown key names the nearest valid one.

        ``where`` prefixes error messages (a file name); ``study`` restricts
        the keys to those of a study's ``[optimize]`` table.
        """
        valid = cls.keys(study)
        tables = {f.name: f.metadata["table"] for f in fields(cls)}
        pre = f"{where}: " if where else ""
        scope = " in [optimize]" if study else ""
        for k, v in data.items():
            if k not in valid:
                raise UsageError(f"{pre}unknown key '{k}'{scope}{suggest(k, valid)}")
            default = cls.__dataclass_fields__[k].default
            if cls.__dataclass_fields__[k].default_factory is dict:  # a table
                if not isinstance(v, Mapping):
                    raise UsageError(f"{pre}[{k}] must be a table")
                sub = tables[k]
                for kk in v if sub else ():
                    if kk not in sub:
                        raise UsageError(f"{pre}unknown key '{kk}' in [{k}]{suggest(kk, sub)}")
            elif isinstance(default, str) and not isinstance(v, str) and not (
                    k == "control" and isinstance(v, control_laws.ControlSpec)):
                raise UsageError(f"{pre}{k} must be a string")
        return cls(**{k: (dict(v) if isinstance(v, Mapping) else v) for k, v in data.items()})

    def merged(self, **changes: Any) -> ProblemSpec:
        """The spec with ``changes`` applied: a value replaces, a mapping updates
        the table key by key (an explicit command line wins over a file); None
        changes nothing."""
        out = {}
        for k, v in changes.items():
            if v is None:
                continue
            old = getattr(self, k)
            if isinstance(old, Scenario):
                old = old.to_dict()
            out[k] = {**old, **v} if isinstance(old, dict) and isinstance(v, Mapping) else v
        return replace(self, **out)

    def to_dict(self) -> dict[str, Any]:
        """Plain values, for records and for a rerun."""
        doc = asdict(self)  # a Scenario becomes the mapping of its fields
        if doc["design"] is not None:
            doc["design"] = list(doc["design"])
        if doc["scenarios"] is not None:
            doc["scenarios"] = [dict(e) for e in doc["scenarios"]]
        doc["control"] = str(self.control)  # the spec text (a validated spec holds a ControlSpec)
        return doc

    # --------------------------------------------------------------- validation
    def validate(self) -> ProblemSpec:
        """Check every key and return the spec normalised (floats, tuples, pairs).

        Raises
        ------
        UsageError
            Naming the key and, for an unknown name, the nearest valid one.
        models.parameters.ParameterError, models.scenario.ScenarioError, models.road.RoadError
            For vehicle parameters or scenario fields out of range.

        A spec this returned is returned as it is (the command line validates
        before resolving, and :func:`optimizer.formulation.problem.resolve` validates what it
        is given): a changed spec is a new object (:meth:`merged`,
        :func:`dataclasses.replace`), checked again.
        """
        if self.__dict__.get("_validated"):
            return self
        model = self.vehicle()
        params, rattle = split_parameters({**self.rattle, **self.parameters})
        base = car_parameters(model, params)  # ParameterError names the parameter
        scenario = self.make_scenario()
        parse_objective(self.objective)
        statistic = check_statistic(self.statistic)
        control = self._control(statistic)
        design = self._design(model, control)
        if self.design is None:  # a semi-active law: its gains (the car's elements as they are)
            design = control_laws.GAINS.get(control.law) or default_design(model, base)
        check_design(model, base, design)
        bounds = self._bounds(model, base, design, control)
        limits = _limits(self.limits, model, base)
        if statistic == "stationary" and (is_nonlinear_car(base) or any(map(is_nonlinear_design, design))):
            raise UsageError("--statistic stationary needs a linear car: the Lyapunov covariance holds "
                             "for linear dynamics only, and this car has nonlinear elements; use "
                             "--statistic record")
        method = solving_method(self.method, statistic, self.scenarios is not None)
        if control.semi_active:  # its switches: SLSQP over the exact simulator (see _control)
            method = RECORD_METHODS[1]
        if statistic == "stationary" and self.scenarios is None:  # load cases: each case's road
            stationary_road(scenario)
        # None: the default K under the stationary statistic; a K given with the record one is an error
        sigma = None if self.sigma is None else to_float(self.sigma, "sigma")
        if sigma is not None and statistic != "stationary":
            raise UsageError("--sigma applies to --statistic stationary only")
        sigma = None if statistic != "stationary" else check_sigma(
            DEFAULT_SIGMA if sigma is None else sigma)
        scenarios = None
        if self.scenarios is not None:
            scenarios = self._entries(model, params, scenario, design, statistic)
        aggregate = check_aggregate(self.aggregate)
        if scenarios is None and aggregate != "mean":
            raise UsageError("aggregate applies to [[scenarios]] only")
        grid = self._grid()
        if statistic == "stationary" and self.grid:
            raise UsageError("--grid-rate, --degree and [grid] set the collocation grid: they apply to "
                             "--statistic record only; the stationary statistic is solved by its "
                             "Lyapunov NLP")
        if self.grid and method != RECORD_METHODS[0]:  # shooting solves on the exact simulator
            raise UsageError("--grid-rate, --degree and [grid] set the collocation grid: they apply to "
                             f"--method {RECORD_METHODS[0]}, not {method}")
        # the run: the global phase and the start (one rule, global_plan), the unseen seeds
        global_plan(self.global_phase, self.starts, self.start is not None, statistic, scenarios is not None)
        if control.law == "active-bound":  # the force trajectory is the only unknown
            design, bounds = (), {}
            # it tunes no design (no start), has no global phase and no unseen-seed validation
            given = [opt for opt, v in (("--start", self.start), ("--global", self.global_phase),
                                        ("--starts", self.starts), ("--validate", self.validation_seeds))
                     if v is not None]
            if given:
                raise UsageError(f"{given[0]} with --control active-bound: the bound tunes no design and "
                                 "is convex (one solve); its clairvoyant force belongs to this record")
        seeds = 0 if control.law == "active-bound" else seed_count(self.validation_seeds, statistic)
        start = None if self.start is None else self._start(
            model, {**base, **control.vehicle_parameters()}, design, bounds)
        out = replace(self, parameters=params, scenario=scenario, design=design, method=method,
                      bounds=bounds, limits=limits, grid=grid, statistic=statistic, sigma=sigma,
                      scenarios=scenarios, aggregate=aggregate, control=control, rattle=rattle,
                      start=start, validation_seeds=seeds)
        out.__dict__["_validated"] = True  # not a field: replace() and asdict() leave it behind
        return out

    def _control(self, statistic: str) -> control_laws.ControlSpec:
        """:attr:`control` parsed (:func:`models.control.parse`) and its cross-field rules: a bound
        over one record or a semi-active (nonlinear) law has no stationary statistic; a
        semi-active damper replaces b2, so b2 is no design variable; the active bound keeps the
        scenario's passive elements (no ``design``)."""
        control = control_laws.parse(self.control)
        flag = f"--control {control.law}"
        if statistic == "stationary" and (control.bound or control.semi_active):
            why = ("a bound over one record has no stationary meaning" if control.bound else
                   "a semi-active damper is nonlinear, so there is no Lyapunov statistic")
            raise UsageError(f"{flag} applies to --statistic record only: {why}")
        names = self.design.split(",") if isinstance(self.design, str) else (self.design or ())
        if (control.semi_active or control.law == "semi-active-bound") and "b2" in [
                str(n).strip() for n in names]:
            raise UsageError(f"--design b2 with {flag}: the controlled damper replaces b2 (its force is "
                             "c(t) v, c in [c_min, c_max])")
        if control.semi_active and self.method == RECORD_METHODS[0]:
            raise UsageError(f"--method collocation with {flag}: the law's switches are tuned over the "
                             "exact simulator; use --method shooting (the default with this law)")
        if control.semi_active and self.scenarios is not None:
            raise UsageError(f"[[scenarios]] with {flag}: a semi-active law is tuned on one scenario "
                             "(--method shooting)")
        if control.law == "active-bound" and self.design is not None:
            raise UsageError(f"--design with {flag}: the bound keeps the scenario's passive elements "
                             "(set them with --set); the force trajectory is the only unknown")
        if control.law == "active-bound" and self.scenarios is not None:
            raise UsageError(f"[[scenarios]] with {flag}: a bound is the best force on one record; "
                             "run one bound per scenario")
        if control.law == "active-bound" and self.method not in (None, RECORD_METHODS[0]):
            raise UsageError(f"--method with {flag}: the bound is found by its own collocation NLP "
                             f"(--grid-rate and --degree set its grid), not by {self.method}")
        return control

    def vehicle(self) -> VehicleModel:
        """The model named by :attr:`model`."""
        if not isinstance(self.model, str) or self.model not in MODELS:
            raise UsageError(f"unknown model '{self.model}'{suggest(self.model, MODELS)}")
        return MODELS[self.model]

    def make_scenario(self) -> Scenario:
        """The :class:`Scenario` of :attr:`scenario` (a mapping of its fields, or a
        Scenario, kept as it is), its road parsed (and cached by the Scenario) once."""
        if isinstance(self.scenario, Scenario):
            self.scenario.make_road()
            return self.scenario
        for k, v in self.scenario.items():
            if k not in SCENARIO_FIELDS:
                raise UsageError(f"unknown key '{k}' in [scenario]{suggest(k, SCENARIO_FIELDS)}")
            if k not in ("road", "seed") and isinstance(v, float) and not math.isfinite(v):
                raise UsageError(f"{k} must be finite")
        try:
            sc = Scenario(**self.scenario)
            sc.make_road()
        except (ScenarioError, RoadError):
            raise
        except TypeError as exc:  # a wrong type from a file
            raise UsageError(f"[scenario]: {exc}") from None
        return sc

    def _design(self, model: VehicleModel,
                control: control_laws.ControlSpec = control_laws.PASSIVE) -> tuple[str, ...]:
        tunable = design_names(model) + control_laws.GAINS.get(control.law, ())
        d = self.design
        if d is None:
            return model.tunable
        if not (isinstance(d, str) or (isinstance(d, (list, tuple)) and all(isinstance(x, str) for x in d))):
            raise UsageError(f"design must be names of {', '.join(tunable)} (a list of strings or "
                             f"'b1,b2'), got {d!r}")
        names = tuple(x.strip() if isinstance(x, str) else x
                      for x in (d.split(",") if isinstance(d, str) else d))
        if not names or any(not n for n in names):
            raise UsageError("--design needs at least one of " + ", ".join(tunable))
        for n in names:
            if not_design_reason(n):
                raise UsageError(f"{n} is not a design variable: {not_design_reason(n)}")
            if n in control_laws.SEMI_ACTIVE_PARAMETERS and n not in tunable:
                laws = [law for law, g in control_laws.GAINS.items() if n in g]
                raise UsageError(f"design variable {n} is a semi-active law's gain: it needs --control "
                                 f"{' or '.join(laws)}" + (f" (not {control.law})" if not control.passive
                                                           else ""))
            if n not in tunable:
                raise UsageError(f"unknown design variable '{n}' for {model.name}{suggest(n, tunable)}")
        if len(set(names)) != len(names):
            raise UsageError("--design lists a variable twice")
        return names

    def _start(self, model: VehicleModel, base: Mapping[str, float], design: tuple[str, ...],
               bounds: Mapping[str, tuple[float, float]]) -> dict[str, float]:
        """The start design's values of the design variables, checked against the problem.

        Its other parameters must equal the problem's (they are not tuned, so a different
        value would be a different car); every start value must lie within its bounds.
        """
        where = self.start_file or "the start design"
        params = dict(self.start)  # numbers: the design file's reader checked them
        missing = [n for n in design if n not in params]
        if missing:
            raise UsageError(f"{where}: no value for the design variable(s) {', '.join(missing)}")
        other = [n for n, v in params.items() if n not in design and v != base[n]]
        if other:
            raise UsageError(f"{where}: {', '.join(f'{n}={params[n]:g}' for n in other)} differs from "
                             "the problem's; set it with --set or [parameters], or tune it with --design")
        for n in design:
            lo, hi = bounds[n]
            if not lo <= params[n] <= hi:
                raise UsageError(f"{where}: start {n}={params[n]:g} is outside its bounds {lo:g}:{hi:g}")
        return {n: params[n] for n in design}

    def _entries(self, model: VehicleModel, params: Mapping[str, float], scenario: Scenario,
                 design: tuple[str, ...], statistic: str) -> list[dict[str, Any]]:
        """``[[scenarios]]`` load cases, every value checked now, before any simulation:
        parameters are numbers within their ranges and no design variable, limits as
        :attr:`limits`, and each case's scenario is built and its road parsed."""
        from .scenarios import FIELDS, case_name

        out = []
        for i, e in enumerate(check_entries(self.scenarios), 1):
            label = f"scenario {i} ({case_name(e, i)})"
            over = {}
            for k, v in (e.get("parameters") or {}).items():
                if k in design:
                    raise UsageError(f"{label}: parameters.{k} is a design variable, shared by every "
                                     "scenario")
                over[k] = parameter_value(k, v, f"{label}: parameters.{k}")
            try:
                car_parameters(model, {**params, **over})
                _limits(e.get("limits") or {}, model, params)
                sc = {k: e[k] for k in FIELDS if k in e}
                case_sc = Scenario(**{**scenario.to_dict(), **sc}) if sc else scenario
                case_sc.make_road()
                if statistic == "stationary":
                    stationary_road(case_sc)
            except (UsageError, ParameterError, ScenarioError, RoadError) as exc:
                raise UsageError(f"{label}: {exc}") from None
            out.append(dict(e))  # as given (the record keeps it): checked, each case is built from it
        return out

    def _bounds(self, model: VehicleModel, base: Mapping[str, float], design: tuple[str, ...],
                control: control_laws.ControlSpec = control_laws.PASSIVE
                ) -> dict[str, tuple[float, float]]:
        gains = control_laws.GAINS.get(control.law, ())
        out = {n: (GAIN_BOX if n in gains else
                   default_box(model, base, n, BOUND_FACTORS) if is_nonlinear_design(n)
                   else default_bounds(model, n, base[n])) for n in design}
        names = design_names(model) + gains
        for n, v in self.bounds.items():
            if n not in names:
                raise UsageError(f"unknown design variable '{n}' in bounds{suggest(n, names)}")
            if n not in design:
                raise UsageError(f"bounds given for '{n}', which is not a design variable")
            out[n] = parse_pair(v, f"bounds for {n}", lo_min=0.0)
        # c_min <= c_max: one tuned against the other fixed keeps to its side of it
        fixed = control.parameters
        for n, other, side in (("c_min", "c_max", 1), ("c_max", "c_min", 0)):
            if n in out and other in gains and other not in out:
                lo, hi = out[n]
                lo, hi = (lo, min(hi, fixed[other])) if side else (max(lo, fixed[other]), hi)
                if lo > hi:
                    raise UsageError(f"bounds for {n} {out[n][0]:g}:{out[n][1]:g} lie beyond {other} = "
                                     f"{fixed[other]:g} N s/m (c_min <= c_max); tune {other} too")
                out[n] = (lo, hi)
        return out

    def validate_grid(self) -> dict[str, Any]:
        """:attr:`grid` checked: known keys, the rate within :data:`GRID_RATE_RANGE`, the
        degree within :data:`DEGREE_RANGE` (the one check of a collocation grid)."""
        return self._grid()

    def _grid(self) -> dict[str, Any]:
        g = dict(self.grid)
        for k in g:
            if k not in GRID_FIELDS:
                raise UsageError(f"unknown key '{k}' in [grid]{suggest(k, GRID_FIELDS)}")
        out: dict[str, Any] = {}
        if "intervals_per_s" in g:
            rate = to_float(g["intervals_per_s"], "grid intervals_per_s")
            lo, hi = GRID_RATE_RANGE
            if not lo <= rate <= hi:
                raise UsageError(f"--grid-rate must be within {lo:g}..{hi:g} intervals per second, "
                                 f"got {rate:g}")
            out["intervals_per_s"] = rate
        if "degree" in g:
            deg = g["degree"]
            lo, hi = DEGREE_RANGE
            if isinstance(deg, bool) or not isinstance(deg, int) or not lo <= deg <= hi:
                raise UsageError(f"--degree must be a whole number {lo}..{hi}, got {deg!r}")
            out["degree"] = deg
        return out


def is_nonlinear_car(nonlinear: Mapping[str, Any]) -> bool:
    """Whether the validated nonlinear parameters ``nonlinear`` fit an element that changes the
    dynamics (``tire_lift_off = 0`` and ``arm_length`` alone do not)."""
    rest = {k: v for k, v in nonlinear.items()
            if k != "arm_length" and not (k == "tire_lift_off" and v == 0.0)}
    return _names_nonlinear(rest)


def _limits(given: Mapping[str, Any], model: VehicleModel,
            params: Mapping[str, Any] | None = None) -> dict[str, float]:
    """``[limits]``: known constraints of ``model`` (with the car's ``params``), each a number > 0."""
    out = {}
    for c, v in given.items():
        check_constraint(c, model, "limit", params)
        val = to_float(v, f"limit {c}")
        if val <= 0:
            raise UsageError(f"limit {c} must be > 0, got {val:g}")
        out[c] = val
    return out


#: The one parameter whose value is not a number: the measured damper table (v, F).
TABLE_PARAMETER = "damper_curve"


def parameter_value(name: str, value: Any, what: str | None = None) -> Any:
    """A vehicle parameter's value from a file or the API: a finite number (:func:`to_float`),
    or for :data:`TABLE_PARAMETER` the table as given (pairs ``(v, F)`` or the pair
    ``(velocities, forces)``; its rules are :func:`models.parameters.validate_nonlinear`'s)."""
    if name == TABLE_PARAMETER:
        return value
    return to_float(value, what or f"parameter {name}")


def car_parameters(model: VehicleModel, given: Mapping[str, Any]) -> dict[str, Any]:
    """The validated parameters of a car, ``given`` (overrides, numbers and the damper table)
    over the model's nominal values: the model's and the nonlinear elements' parameters
    (:meth:`models.vehicle.VehicleModel.car_params`), with the car's cross-field rule.

    Raises
    ------
    models.parameters.ParameterError
        A value out of range or a rule of the elements (naming the parameter); ``b2`` given
        with a damper table, which replaces ``b2 v`` (``b2_rebound`` likewise, by the models).
    """
    out = model.car_params(given)
    if TABLE_PARAMETER in out and "b2" in given:
        raise ParameterError("b2 has no meaning with a damper curve: the measured table replaces b2 v "
                             "(scale it with curve_compression_scale and curve_rebound_scale)")
    return out


def split_parameters(values: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, float]]:
    """Parameter values (``--set``, ``[parameters]``, the API's ``parameters``) as numbers (the
    damper table as given), split into (vehicle parameter overrides, travel limits in m); the
    lower control arm must be longer than a given ``rattle_space``
    (:func:`models.parameters.check_travel`)."""
    from qcar.models.parameters import check_travel
    from qcar.models.validity import split_rattle

    over = {k: parameter_value(k, v) for k, v in values.items()}
    try:
        vehicle, rattle = split_rattle(over)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    check_travel(vehicle, rattle)
    return vehicle, rattle


def to_float(value: Any, what: str) -> float:
    """A finite float from a number, or a one-line :class:`UsageError` naming ``what``.

    The one check of a numeric value from a ``--config`` file, a study file, a
    ``design.toml`` and the Python API: a number is an int or a float, not a
    boolean (TOML ``true`` would read as 1.0) and not a string (``"0.02"``).
    Command-line text is converted first, by :func:`optimizer.formulation.options.parse_float`.
    """
    if isinstance(value, bool):
        raise UsageError(f"{what} must be a number, got the boolean {str(value).lower()}")
    if isinstance(value, str):
        raise UsageError(f"{what} must be a number, got the string {value!r} (write numbers unquoted)")
    if not isinstance(value, numbers.Real):
        raise UsageError(f"{what} must be a number, got {describe(value)}")
    try:
        v = float(value)
    except OverflowError:  # an int beyond the float range (from Python)
        v = math.inf
    if not math.isfinite(v):
        raise UsageError(f"{what} must be finite, got {value!r}")
    return v


def describe(value: Any) -> str:
    """What a wrong value is, for messages: ``a string 'x'``, ``a list [1, 2]``, ``a table``."""
    kind = {str: "a string", bool: "a boolean", int: "an integer", float: "a number",
            list: "a list", tuple: "a list", dict: "a table"}.get(type(value), type(value).__name__)
    if isinstance(value, dict):
        return kind
    text = repr(value)
    return f"{kind} {text if len(text) <= 60 else text[:57] + '...'}"


def parse_pair(value: Any, what: str, lo_min: float | None = None) -> tuple[float, float]:
    """A pair ``[lo, hi]`` of numbers to floats with ``lo < hi`` (and ``lo >= lo_min``).

    Command-line text ``LO:HI`` is split by :func:`optimizer.formulation.options.parse_float_pair` first.
    """
    if isinstance(value, (str, bytes, Mapping)):
        raise UsageError(f"{what} must be a pair [LO, HI] of numbers, got {describe(value)}")
    try:
        lo, hi = value
    except (TypeError, ValueError):
        raise UsageError(f"{what} must be a pair [LO, HI] of numbers, got {describe(value)}") from None
    lo, hi = to_float(lo, f"lower {what}"), to_float(hi, f"upper {what}")
    if lo >= hi:
        raise UsageError(f"{what}: LO must be < HI, got {lo:g}:{hi:g}")
    if lo_min is not None and lo < lo_min:
        raise UsageError(f"{what}: LO must be >= {lo_min:g}, got {lo:g}")
    return lo, hi


#: The largest TOML file read (config, study, design.toml), checked before reading it.
MAX_TOML_BYTES = 16 * 2**20
#: The deepest nesting of tables and arrays in a TOML file (the document itself is level 1).
MAX_DEPTH = 100


def regular_file(path: str | Path, what: str = "file") -> os.stat_result:
    """``os.stat`` of ``path`` if it is a regular file, else a one-line :class:`UsageError`.

    Checked before the file is opened, so that a FIFO (or a device) never blocks
    a read and a directory is named as one.
    """
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise UsageError(f"{path}: no such {what}") from None
    except OSError as exc:
        raise UsageError(f"{path}: cannot read: {exc.strerror}") from None
    if not stat.S_ISREG(st.st_mode):
        kind = ("a directory" if stat.S_ISDIR(st.st_mode) else "a FIFO" if stat.S_ISFIFO(st.st_mode)
                else "a device or socket")
        raise UsageError(f"{path}: {kind}, not a regular {what}")
    return st


def nesting_depth(data: Any) -> int:
    """The deepest nesting of dicts and lists in ``data`` (a scalar is 0, ``{}`` 1), without recursion."""
    deepest = 0
    stack = [(data, 1)]
    while stack:
        value, depth = stack.pop()
        if isinstance(value, dict):
            items = value.values()
        elif isinstance(value, list):
            items = value
        else:
            continue
        deepest = max(deepest, depth)
        if depth > MAX_DEPTH:  # deep enough to refuse: no need to walk the rest
            return depth
        stack.extend((v, depth + 1) for v in items)
    return deepest


def read_toml(path: str | Path, what: str = "file") -> dict:
    """Parse a TOML file; every TOML input (``--config``, a study, ``design.toml``) is read here.

    Raises
    ------
    UsageError
        One line naming the file: missing, not a regular file (a FIFO is refused
        before it is opened), larger than :data:`MAX_TOML_BYTES`, not UTF-8,
        invalid TOML, or nested deeper than :data:`MAX_DEPTH` levels.
    """
    st = regular_file(path, what)
    if st.st_size > MAX_TOML_BYTES:
        raise UsageError(f"{path}: {st.st_size:,} bytes; a TOML input is at most {MAX_TOML_BYTES:,} bytes")
    try:
        # O_NONBLOCK: a file swapped for a FIFO after the check still does not block the open
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
        with os.fdopen(fd, "rb") as f:
            if not stat.S_ISREG(os.fstat(f.fileno()).st_mode):
                raise UsageError(f"{path}: not a regular {what}")
            data = f.read(MAX_TOML_BYTES + 1)
    except OSError as exc:
        raise UsageError(f"{path}: cannot read: {exc.strerror}") from None
    if len(data) > MAX_TOML_BYTES:
        raise UsageError(f"{path}: a TOML input is at most {MAX_TOML_BYTES:,} bytes")
    deep = UsageError(f"{path}: nested deeper than {MAX_DEPTH} levels of tables and arrays")
    try:
        doc = tomllib.loads(data.decode("utf-8"))
    except UnicodeDecodeError:
        raise UsageError(f"{path}: not UTF-8 text") from None
    except tomllib.TOMLDecodeError as exc:
        raise UsageError(f"{path}: invalid TOML: {exc}") from None
    except RecursionError:  # the parser recurses into nested arrays and inline tables
        raise deep from None
    if nesting_depth(doc) > MAX_DEPTH:  # dotted keys and [a.b.c] headers nest without recursing
        raise deep
    return doc



def check_seed_count(value: Any) -> int:
    """``--validate K``: a whole number ``0..MAX_SEEDS``, else a one-line :class:`UsageError`."""
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= MAX_SEEDS:
        raise UsageError(f"--validate must be a whole number 0..{MAX_SEEDS}, got {value!r}")
    return int(value)


def seed_count(value: Any, statistic: str = "record") -> int:
    """The unseen seeds of a run from ``--validate K`` as given (None: not given).

    The one rule of ``--validate``, for :meth:`ProblemSpec.validate` (the command line and
    the Python API): K is :func:`check_seed_count`'s whole number; not given, the record
    statistic takes :data:`DEFAULT_SEEDS` and the stationary statistic, which has no unseen
    records, none; a K > 0 with the stationary statistic is an error, never ignored.
    """
    if value is None:
        return 0 if statistic == "stationary" else DEFAULT_SEEDS
    count = check_seed_count(value)
    if statistic == "stationary" and count:
        raise UsageError("--validate applies to --statistic record only (the stationary optimum is "
                         "verified by a simulation over a full road period)")
    return count


#: At most this many local solves in the global phase (``--starts``; each screens 32 designs).
MAX_STARTS = 1000


def global_plan(global_phase: bool | None, starts: int | None, start: bool = False,
                statistic: str = "record", cases: bool = False) -> tuple[bool, int | None]:
    """Whether the global phase runs, and its local solves, from the options as given.

    The one rule for ``--global``, ``--starts`` and ``--start``, used by the
    command line and the driver (:func:`optimizer.optimization.driver.optimize`) alike:

    * the global phase runs by default on one record scenario, except with a
      start design (``--start``: the start is the candidate); ``--start`` with
      ``--global on`` runs both, the start one more candidate;
    * ``--starts N`` needs N >= 1 and the global phase: with the phase off it
      would be ignored, so it is an error, never silent;
    * the stationary statistic and load cases have no global phase and take no
      start: ``--global``, ``--starts`` or ``--start`` there is an error.

    Parameters
    ----------
    global_phase : bool or None
        ``--global on/off``; None when not given.
    starts : int or None
        ``--starts``; None when not given.
    start : bool
        A start design is given (``--start``).
    statistic : str
        ``record`` or ``stationary``.
    cases : bool
        The problem has load cases (``[[scenarios]]``).

    Returns
    -------
    (run, starts)
        Whether the phase runs, and ``starts`` (None: the phase's default).

    Raises
    ------
    UsageError
        For an option that would be ignored or is out of range.
    """
    if starts is not None and starts < 1:
        raise UsageError(f"--starts must be >= 1, got {starts}")
    if starts is not None and starts > MAX_STARTS:
        raise UsageError(f"--starts must be <= {MAX_STARTS:,} (one local solve each), got {starts}")
    given = [o for o, v in (("--global", global_phase), ("--starts", starts)) if v is not None]
    if start:
        given.append("--start")
    if statistic != "record" or cases:
        if given:
            where = "--statistic stationary" if statistic != "record" else "load cases ([[scenarios]])"
            raise UsageError(f"{', '.join(given)} apply to one record scenario only; {where} is solved "
                             "by one NLP from the nominal design")
        return False, None
    run = (not start) if global_phase is None else bool(global_phase)
    if starts is not None and not run:
        why = "--global off" if global_phase is not None else "--start (add --global on to run it too)"
        raise UsageError(f"--starts sets the global phase, which is off with {why}")
    return run, starts
