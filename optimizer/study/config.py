"""Study files (TOML): reading, validation and expansion into cases.

Everything the user wrote is checked here, before any case runs and before
anything is written: unknown keys (with the nearest valid key suggested),
types, ranges, kinds, models, parameters and roads. Errors are
:class:`optimizer.formulation.errors.UsageError` naming the file.
"""
from __future__ import annotations

import itertools
import math
import re
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from qcar.models.parameters import NONLINEAR_UNITS, ParameterError
from qcar.models.road import RoadError
from qcar.models.scenario import Scenario, ScenarioError
from qcar.models.vehicle import DEFAULT_MODEL, MODELS

from ..formulation.errors import INPUT_ERRORS, UsageError
from ..formulation.errors import suggest as _suggest
from ..formulation.spec import (
    RECORD_METHODS,
    SCENARIO_FIELDS,
    ProblemSpec,
    car_parameters,
    describe,
    read_toml,
    to_float,
)
from ..formulation.statistic import stationary_road
from ..pareto.settings import FrontSpec

#: Study kinds run by this version.
KINDS = ("variation", "grid", "sample", "optimize", "pareto")

#: Units of the scenario fields (:data:`optimizer.formulation.spec.SCENARIO_FIELDS`).
SCENARIO_UNITS = {"road": "", "speed_kmh": "km/h", "duration_s": "s", "seed": "-",
                  "dt": "s", "lead_in_s": "s"}

#: Top-level keys, and the kinds each is valid for (None: every kind).
TOP_KEYS: dict[str, tuple[str, ...] | None] = {
    "name": None, "kind": None, "model": None, "description": None,
    "scenario": None, "parameters": None, "damper": None, "batch": None,
    "vary": ("variation", "grid", "optimize"),
    "control": ("variation", "grid", "sample"),
    "reference": ("variation",),
    "n": ("sample",), "method": ("sample",), "seed": ("sample",), "ranges": ("sample",),
    "optimize": ("optimize", "pareto"),
    "pareto": ("pareto",),
}
VARY_KEYS = ("name", "values")
OPTIMIZE_KEYS = ProblemSpec.keys(study=True)
SAMPLE_METHODS = ("lhs", "random")
REFERENCES = ("paper",)

#: Designs per vectorised batch (one task); part of the study, so results never
#: depend on --jobs or on the scheduler.
DEFAULT_BATCH = 250
MAX_CASES = 1_000_000


@dataclass
class Case:
    """One run: the varied fields' values and the full inputs."""

    case_id: int
    fields: dict[str, Any]
    params: dict[str, float]
    scenario: dict[str, Any]
    label: str = ""


@dataclass
class Study:
    """A validated study, every default filled in."""

    path: Path
    name: str
    kind: str
    model: str
    description: str
    scenario: dict[str, Any]
    parameters: dict[str, float]
    overrides: dict[str, float]
    vary: list[dict[str, Any]]
    sample: dict[str, Any] | None
    optimize: dict[str, Any] | None
    batch: int
    reference: str | None
    fields: tuple[str, ...]
    cases: list[Case] = field(default_factory=list)
    pareto: dict[str, Any] | None = None
    #: The checked ``[optimize]`` spec over the study's model, parameters and scenario
    #: (defaults not filled in: each case's resolve fills them from its own design).
    spec: ProblemSpec | None = None
    #: The damper-curve file ``[damper] curve`` names (None without one): an input of the run.
    curve_file: str | None = None
    #: The control law of every case (its canonical spec text), unless ``control`` is varied.
    control: str = "passive"

    @property
    def controlled(self) -> bool:
        """Whether any case has a control law (the study's, or a varied one)."""
        return self.control != "passive" or "control" in self.fields

    def resolved(self) -> dict[str, Any]:
        """The study as recorded in ``study.json`` (what a rerun needs)."""
        doc: dict[str, Any] = {"name": self.name, "kind": self.kind, "model": self.model,
                               "description": self.description, "scenario": dict(self.scenario),
                               "parameters": dict(self.parameters), "batch": self.batch}
        if self.kind in ("variation", "grid", "optimize"):
            doc["vary"] = [dict(v) for v in self.vary]
        if self.sample is not None:
            doc["sample"] = dict(self.sample)
        if self.optimize is not None:
            doc["optimize"] = dict(self.optimize)
        if self.pareto is not None:
            doc["pareto"] = dict(self.pareto)
        if self.reference is not None:
            doc["reference"] = self.reference
        if self.control != "passive":
            doc["control"] = self.control
        doc["fields"] = list(self.fields)
        doc["n_cases"] = len(self.cases)
        return doc


class _Ctx:
    def __init__(self, path: Path) -> None:
        self.path = path

    def fail(self, msg: str) -> UsageError:
        return UsageError(f"{self.path}: {msg}")

    def keys(self, table: dict, valid, where: str) -> None:
        for k in table:
            if k not in valid:
                raise self.fail(f"unknown key '{k}' in {where}{_suggest(k, valid)}")

    def table(self, value: Any, where: str) -> dict:
        if not isinstance(value, dict):
            raise self.fail(f"{where} must be a table, got {describe(value)}")
        return value

    def string(self, value: Any, where: str) -> str:
        if not isinstance(value, str):
            raise self.fail(f"{where} must be a string, got {describe(value)}")
        return value

    def integer(self, value: Any, where: str, lo: int = 0) -> int:
        if not isinstance(value, int) or isinstance(value, bool):
            raise self.fail(f"{where} must be a whole number, got {describe(value)}")
        if value < lo:
            raise self.fail(f"{where} must be >= {lo}, got {value}")
        return value

    def number(self, value: Any, where: str) -> float:
        try:
            return to_float(value, where)  # the one number check, as --config's
        except UsageError as exc:
            raise self.fail(str(exc)) from None


def _field_value(ctx: _Ctx, name: str, value: Any, where: str) -> Any:
    """Type-check one value of a vehicle parameter or scenario field (or of an optimize study's
    ``design``: a list of names, kept as the text ``b1,b2,k1,k2``, as ``--design`` takes it)."""
    if name == "design":
        if not (isinstance(value, list) and value and all(isinstance(x, str) for x in value)):
            raise ctx.fail(f"{where} must be a non-empty list of design variable names, got "
                           f"{describe(value)}")
        return ",".join(value)
    if name == "road":
        return ctx.string(value, where)
    if name == "seed":
        return ctx.integer(value, where)
    if name == "control":
        return _control(ctx, value, where)
    return ctx.number(value, where)


def _control(ctx: _Ctx, value: Any, where: str) -> str:
    """A control spec (:func:`models.control.parse`) a simulation runs, as its canonical text."""
    from qcar.models.control import check_simulable, parse

    try:
        return str(check_simulable(parse(ctx.string(value, where))))
    except UsageError as exc:
        raise ctx.fail(f"{where}: {exc}") from None


def load_study(path: str | Path) -> Study:
    """Read, validate and expand a study file into its cases.

    The steps: the top level (:func:`_header`: kind, name, description, model, batch), the
    fields a study may set or vary (:func:`_known_fields`) and its control law, the base case
    (:func:`_base`: ``[scenario]``, ``[parameters]`` and ``[damper]``), the kind's own tables
    (:func:`_tables`: ``[[vary]]``, the sample, ``[optimize]``, ``[pareto]``, ``reference``),
    and the expansion into cases, each checked (:func:`_cases`).
    """
    path = Path(path)
    raw = read_toml(path)
    ctx = _Ctx(path)
    kind, name, description, model, batch = _header(ctx, raw)
    vehicle, known_fields = _known_fields(model, kind)
    control = _control(ctx, raw.get("control", "passive"), "control")
    base = _base(ctx, raw, model, vehicle, known_fields, control)
    tables = _tables(ctx, raw, kind, model, known_fields, base)
    fields = (tuple(v["name"] for v in tables.vary) if tables.sample is None
              else tuple(tables.sample["ranges"]))
    cases = _cases(ctx, kind, model, tables, fields, base, control)
    return Study(path=path, name=name, kind=kind, model=model.name, description=description,
                 scenario=base.scenario, parameters=base.parameters, overrides=base.overrides,
                 vary=tables.vary, sample=tables.sample, optimize=tables.optimize, batch=batch,
                 reference=tables.reference, fields=fields, cases=cases, pareto=tables.pareto,
                 spec=tables.spec, curve_file=base.curve_file, control=control)


def _header(ctx: _Ctx, raw: dict) -> tuple[str, str, str, Any, int]:
    """The top level: every key known and valid for the kind; ``(kind, name, description,
    model, batch)``."""
    ctx.keys(raw, TOP_KEYS, "the top level")
    if "kind" not in raw:
        raise ctx.fail(f"missing key 'kind' ({' | '.join(KINDS)})")
    kind = ctx.string(raw["kind"], "kind")
    if kind not in KINDS:
        raise ctx.fail(f"unknown kind '{kind}'{_suggest(kind, KINDS)}")
    for k, kinds in TOP_KEYS.items():
        if k in raw and kinds is not None and kind not in kinds:
            raise ctx.fail(f"key '{k}' is not valid for kind = \"{kind}\" "
                           f"(only for {', '.join(kinds)})")
    name = ctx.string(raw.get("name", ctx.path.stem), "name")
    if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._-]*", name):
        raise ctx.fail(f"name '{name}' must be letters, digits, '.', '_' or '-' (it names a folder)")
    description = ctx.string(raw.get("description", ""), "description")
    model_name = ctx.string(raw.get("model", DEFAULT_MODEL), "model")
    if model_name not in MODELS:
        raise ctx.fail(f"unknown model '{model_name}'{_suggest(model_name, MODELS)}")
    batch = ctx.integer(raw.get("batch", DEFAULT_BATCH), "batch", lo=1)
    return kind, name, description, MODELS[model_name], batch


def _known_fields(model, kind: str) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """``(the parameters [parameters] may set, the fields a study may vary)``: the model's
    parameters and the nonlinear elements' numbers (the damper table is ``[damper]``'s), the
    scenario's fields and, for a variation or grid study, the control law."""
    vehicle = tuple(model.parameters) + tuple(n for n in NONLINEAR_UNITS if n != "damper_curve" and
                                              (model.seat_elements or n != "b1_rebound"))
    # tire_lift_off says which elements the car has: one value for the study, never varied
    known_fields = tuple(n for n in vehicle if n != "tire_lift_off") + SCENARIO_FIELDS
    if kind in ("variation", "grid"):  # a varied control law: each value a spec
        known_fields += ("control",)
    return vehicle, known_fields


@dataclass
class _Base:
    """The base case of a study (:func:`_base`): its scenario fields, its parameter
    overrides as given (the damper table included), every parameter, the damper curve's
    file, and every field's base value (``values``: parameters, elements, scenario, law)."""

    scenario: dict[str, Any]
    overrides: dict[str, Any]
    parameters: dict[str, Any]
    curve_file: str | None
    values: dict[str, Any]


def _base(ctx: _Ctx, raw: dict, model, vehicle: tuple[str, ...], known_fields: tuple[str, ...],
          control: str) -> _Base:
    """The base case: ``[scenario]`` (its road parsed), ``[parameters]`` (the model's and the
    elements' numbers) and ``[damper]`` (the measured table, from its CSV relative to the
    study file)."""
    sc_raw = ctx.table(raw.get("scenario", {}), "[scenario]")
    ctx.keys(sc_raw, SCENARIO_FIELDS, "[scenario]")
    sc_fields = {k: _field_value(ctx, k, v, f"scenario.{k}") for k, v in sc_raw.items()}
    base_scenario = _scenario(ctx, sc_fields, "[scenario]").to_dict()
    p_raw = ctx.table(raw.get("parameters", {}), "[parameters]")
    for k in p_raw:
        if k not in vehicle:
            hint = " (a damper table is [damper] curve = \"FILE.csv\")" if k == "damper_curve" else ""
            raise ctx.fail(f"unknown key '{k}' in [parameters]: not a {model.name} vehicle parameter"
                           f"{hint or _suggest(k, vehicle)}")
    overrides: dict[str, Any] = {k: ctx.number(v, f"parameters.{k}") for k, v in p_raw.items()}
    curve_file = None
    if "damper" in raw:
        from ..formulation.dampercurve import from_table

        table = from_table(raw["damper"], ctx.path.parent, str(ctx.path))
        overrides["damper_curve"] = [[v, f] for v, f in zip(*table)]
        curve_file = str(table.path)
    base_params = _params(ctx, model, overrides, "[parameters]")
    # an element's field absent from [parameters]: its neutral value (b2_rebound = b2, scales 1),
    # else not fitted (an empty cell)
    neutral = {"b2_rebound": base_params.get("b2"), "b1_rebound": base_params.get("b1"),
               "curve_rebound_scale": 1.0, "curve_compression_scale": 1.0}
    absent = {k: neutral.get(k) for k in known_fields if k in NONLINEAR_UNITS}
    return _Base(base_scenario, overrides, base_params, curve_file,
                 {**absent, **base_params, **base_scenario, "control": control})


@dataclass
class _Tables:
    """A study's tables of its kind, checked (:func:`_tables`)."""

    vary: list[dict[str, Any]]
    sample: dict[str, Any] | None
    spec: ProblemSpec | None
    optimize: dict[str, Any] | None
    pareto: dict[str, Any] | None
    reference: str | None


def _tables(ctx: _Ctx, raw: dict, kind: str, model, known_fields: tuple[str, ...], base: _Base) -> _Tables:
    """The tables of the study's kind: ``[[vary]]``, the sample (``n``, ``method``, ``seed``,
    ``[ranges]``), ``[optimize]`` (its :class:`ProblemSpec`), ``[pareto]`` and ``reference``."""
    vary: list[dict[str, Any]] = []
    sample = optimize = pareto = spec = reference = None
    if kind in ("variation", "grid", "optimize"):
        # an optimize study may also vary its design variables (each value a list of names)
        vary = _vary(ctx, raw.get("vary"), known_fields + (("design",) if kind == "optimize" else ()),
                     model, kind)
    if kind == "sample":
        sample = _sample(ctx, raw, known_fields, model)
    if kind in ("optimize", "pareto"):
        designs_varied = next((v["values"] for v in vary if v["name"] == "design"), None)
        spec, optimize = _optimize(ctx, raw.get("optimize", {}), model, base.scenario, base.overrides,
                                   designs_varied)
    if kind == "pareto":
        pareto = _pareto(ctx, raw.get("pareto"), model, optimize)
    if "reference" in raw:
        reference = ctx.string(raw["reference"], "reference")
        if reference not in REFERENCES:
            raise ctx.fail(f"unknown reference '{reference}'{_suggest(reference, REFERENCES)}")
    return _Tables(vary, sample, spec, optimize, pareto, reference)


def _cases(ctx: _Ctx, kind: str, model, tables: _Tables, fields: tuple[str, ...], base: _Base,
           control: str) -> list[Case]:
    """The study's cases, at most :data:`MAX_CASES`: each distinct scenario built and its road
    parsed (for a stationary ``[optimize]``, checked to be stationary) once, each nonlinear or
    controlled car checked under its law."""
    vary, sample, optimize = tables.vary, tables.sample, tables.optimize
    base_params, base_scenario, overrides = base.parameters, base.scenario, base.overrides
    count = (1 + sum(len(v["values"]) for v in vary) if kind == "variation"
             else math.prod(len(v["values"]) for v in vary))
    if kind != "sample" and count > MAX_CASES:
        raise ctx.fail(f"the [[vary]] tables make {count:.3g} cases (the product of their value "
                       f"counts); at most {MAX_CASES:,}, as for n of a sample study")
    if kind == "variation":
        designs = _variation_designs(vary, base.values)
    elif kind == "sample":
        designs = _sample_designs(sample)
    else:
        designs = _grid_designs(vary)
    cases = []
    checked: set = set()
    nonlinear = any(k in NONLINEAR_UNITS for k in (*base_params, *fields))
    # a varied element's neutral value in the cases that do not vary it (b2_rebound = b2, scale 1)
    filled = {k: base.values[k] for k in fields if k in NONLINEAR_UNITS and base.values.get(k) is not None}
    for i, (label, values) in enumerate(designs):
        params = {**base_params, **filled}
        scenario = dict(base_scenario)
        for k, v in values.items():
            if k == "design":  # the case's design variables, not a parameter (see _optimize_case)
                params["design"] = v
                continue
            if k != "control":
                (scenario if k in SCENARIO_FIELDS else params)[k] = v
        key = tuple(scenario[k] for k in SCENARIO_FIELDS)
        if key not in checked:
            sc = _scenario(ctx, scenario, f"case {i} ({_show(values)})")
            if optimize and optimize.get("statistic") == "stationary":
                try:
                    stationary_road(sc)
                except UsageError as exc:
                    raise ctx.fail(f"case {i} ({_show(values)}): {exc}") from None
            checked.add(key)
        law = values.get("control", control)
        if nonlinear or law != "passive":  # the elements' rules (a gap needs stop_k, ...), with the law's
            _case_car(ctx, model, {k: v for k, v in params.items()
                                   if k != "design" and (k in overrides or k in values)},
                      law, f"case {i} ({_show(values)})")
        if law != "passive" or "control" in fields:
            params["control"] = law  # the case's law (cases.py simulates each law's cases together)
        full = {k: (values[k] if k in values else base.values[k]) for k in fields}
        cases.append(Case(i, full, params, scenario, label))
    return cases


def _show(values: dict) -> str:
    return ", ".join(f"{k}={v}" for k, v in values.items()) or "base case"


def _scenario(ctx: _Ctx, fields: dict, where: str) -> Scenario:
    try:
        sc = Scenario(**fields)
        sc.make_road()
    except (ScenarioError, RoadError) as exc:
        raise ctx.fail(f"{where}: {exc}") from None
    return sc


def _params(ctx: _Ctx, model, values: dict, where: str) -> dict[str, Any]:
    """The car's parameters (numbers; a damper table as its pairs [v, F]), checked by the one
    rule of a car (:func:`optimizer.formulation.spec.car_parameters`)."""
    try:
        p = car_parameters(model, values)
    except ParameterError as exc:
        raise ctx.fail(f"{where}: {exc}") from None
    return {k: ([[float(v), float(f)] for v, f in zip(*val)] if k == "damper_curve" else float(val))
            for k, val in p.items()}


def _case_car(ctx: _Ctx, model, values: dict, law: str, where: str) -> None:
    """A case's car under its control law, checked as the simulator checks it (a semi-active law
    with a dual-rate damper is an error)."""
    from qcar.models.control import parse
    from qcar.models.nonlinear import split_params

    try:
        split_params(model, _params(ctx, model, values, where), parse(law))
    except ParameterError as exc:
        raise ctx.fail(f"{where}: {exc}") from None


def _check_field(ctx: _Ctx, name: Any, known: tuple, model, where: str) -> str:
    name = ctx.string(name, f"{where} name")
    if name not in known:
        raise ctx.fail(f"{where}: unknown field '{name}': not a {model.name} vehicle parameter "
                       f"or a scenario field{_suggest(name, known)}")
    return name


def _check_values(ctx: _Ctx, model, name: str, values: list, where: str) -> None:
    """Validate the range of every value of a parameter or scenario field."""
    if name in SCENARIO_FIELDS or name in NONLINEAR_UNITS or name in ("control", "design"):
        return  # each case's scenario, car with nonlinear elements, law or design is checked elsewhere
    for v in values:
        _params(ctx, model, {name: v}, where)


def _vary(ctx: _Ctx, raw: Any, known: tuple, model, kind: str) -> list[dict[str, Any]]:
    if raw is None:
        if kind == "optimize":
            return []
        raise ctx.fail(f"a {kind} study needs at least one [[vary]] table with name and values")
    if not isinstance(raw, list) or not all(isinstance(t, dict) for t in raw):
        raise ctx.fail("vary must be an array of tables: [[vary]] name = \"...\" values = [...]")
    if not raw and kind != "optimize":
        raise ctx.fail(f"a {kind} study needs at least one [[vary]] table")
    out, seen = [], set()
    for i, t in enumerate(raw, 1):
        where = f"[[vary]] #{i}"
        ctx.keys(t, VARY_KEYS, where)
        for k in VARY_KEYS:
            if k not in t:
                raise ctx.fail(f"{where}: missing key '{k}'")
        name = _check_field(ctx, t["name"], known, model, where)
        if name in seen:
            raise ctx.fail(f"{where}: field '{name}' is varied twice")
        seen.add(name)
        vals = t["values"]
        if not isinstance(vals, list):
            raise ctx.fail(f"{where} ({name}): values must be a list, got {describe(vals)}")
        if not vals:
            raise ctx.fail(f"{where} ({name}): values is empty; give at least one value")
        vals = [_field_value(ctx, name, v, f"{where} ({name}) value") for v in vals]
        vals = list(dict.fromkeys(vals))  # drop repeats, keep the order
        _check_values(ctx, model, name, vals, f"{where} ({name})")
        out.append({"name": name, "values": vals})
    return out


def _sample(ctx: _Ctx, raw: dict, known: tuple, model) -> dict[str, Any]:
    if "n" not in raw:
        raise ctx.fail("a sample study needs n, the number of designs")
    n = ctx.integer(raw["n"], "n", lo=1)
    if n > MAX_CASES:
        raise ctx.fail(f"n = {n} is more than {MAX_CASES} designs")
    method = ctx.string(raw.get("method", "lhs"), "method")
    if method not in SAMPLE_METHODS:
        raise ctx.fail(f"unknown method '{method}'{_suggest(method, SAMPLE_METHODS)}")
    seed = ctx.integer(raw.get("seed", 0), "seed")
    if "ranges" not in raw:
        raise ctx.fail("a sample study needs [ranges] with name = [lo, hi] for each sampled field")
    rng_raw = ctx.table(raw["ranges"], "[ranges]")
    if not rng_raw:
        raise ctx.fail("[ranges] is empty; give name = [lo, hi] for each sampled field")
    ranges: dict[str, list] = {}
    for k, v in rng_raw.items():
        where = f"[ranges] {k}"
        if k not in known:
            raise ctx.fail(f"unknown key '{k}' in [ranges]: not a {model.name} vehicle parameter "
                           f"or a scenario field{_suggest(k, known)}")
        if k == "road":
            raise ctx.fail(f"{where}: the road is not numeric; vary road classes in a grid study")
        if not isinstance(v, list) or len(v) != 2:
            raise ctx.fail(f"{where} must be [lo, hi], got {v!r}")
        lo, hi = (_field_value(ctx, k, x, where) for x in v)
        if not lo <= hi if k == "seed" else not lo < hi:
            raise ctx.fail(f"{where}: lo must be below hi, got [{lo}, {hi}]")
        _check_values(ctx, model, k, [lo, hi], where)
        ranges[k] = [lo, hi]
    return {"n": n, "method": method, "seed": seed, "ranges": ranges}


def _optimize(ctx: _Ctx, raw: Any, model, scenario: dict, overrides: dict,
              designs: list | None = None) -> tuple[ProblemSpec, dict[str, Any]]:
    """``[optimize]``: the keys of :class:`optimizer.formulation.spec.ProblemSpec` a study may set,
    checked by its one :meth:`~optimizer.formulation.spec.ProblemSpec.validate` with the study's
    model, scenario and parameters (as ``qcar optimize`` checks them).

    Returns the spec as given (each case resolves it over its own design) and the
    table as ``study.json`` records it."""
    raw = dict(ctx.table(raw, "[optimize]"))
    # validate: unseen road seeds on which each case's optimum is checked (qcar optimize --validate)
    seeds = ctx.integer(raw.pop("validate"), "optimize.validate", lo=0) if "validate" in raw else 0
    if designs is not None and "design" in raw:
        raise ctx.fail("[optimize] design and a [[vary]] of design: give the design variables once")
    try:
        given = ProblemSpec.from_mapping(raw, study=True)
    except UsageError as exc:
        raise ctx.fail(str(exc)) from None
    given = replace(given, model=model.name, parameters=dict(overrides), scenario=dict(scenario))
    try:
        spec = given.validate()
        for d in designs or ():  # each varied design, checked as qcar optimize checks it
            replace(given, design=d).validate()
    except INPUT_ERRORS as exc:
        raise ctx.fail(f"[optimize]: {exc}") from None
    statistic = spec.statistic
    if seeds and statistic != "record":
        raise ctx.fail("optimize.validate applies to the record statistic only")
    # the record of a stationary study names the record statistic's default method, as it always has
    tuned = (list(spec.design) if designs is None
             else list(dict.fromkeys(n for d in designs for n in d.split(","))))
    out = {"objective": spec.objective, "design": tuned,
           "bounds": {k: list(spec.bounds[k]) for k in raw.get("bounds", {})},
           "limits": dict(spec.limits), "method": spec.method if statistic == "record" else RECORD_METHODS[0]}
    if statistic == "stationary":  # record studies keep their resolved form (and bytes)
        out.update(statistic=statistic, sigma=spec.sigma)
    if spec.scenarios is not None:
        out["scenarios"] = [dict(e) for e in spec.scenarios]  # each one checked by validate()
        out["aggregate"] = spec.aggregate
    if seeds:
        out["validate"] = seeds
    return given, out


def _pareto(ctx: _Ctx, raw: Any, model, optimize: dict[str, Any]) -> dict[str, Any]:
    """``[pareto]``: tradeoff, points, range = [lo, hi], method, intervals_per_s, degree."""
    if raw is None:
        raise ctx.fail("a pareto study needs a [pareto] table with tradeoff = \"NAME\"")
    raw = ctx.table(raw, "[pareto]")
    front = FrontSpec.from_mapping(raw, str(ctx.path), study=True)
    if optimize["method"] != "collocation":
        raise ctx.fail("a pareto study chooses its method with pareto.method = \"shooting\" "
                       "(the default) or \"collocation\", not optimize.method")
    if "scenarios" in optimize:
        raise ctx.fail("a pareto study takes one scenario; [[optimize.scenarios]] apply to optimize studies")
    try:
        front = front.validate(model.name, optimize["limits"], optimize.get("statistic", "record"))
    except UsageError as exc:
        raise ctx.fail(f"[pareto]: {exc}") from None
    out: dict[str, Any] = {"tradeoff": front.tradeoff, "points": front.points,
                           "range": list(front.range) if front.range else None}
    if front.method is not None:
        out["method"] = front.method
    out.update(front.grid)
    return out


def _variation_designs(vary: list[dict], base: dict) -> list[tuple[str, dict]]:
    """The base case, then one field at a time (values equal to the base are the base case)."""
    out: list[tuple[str, dict]] = [("nominal", {})]
    for v in vary:
        for x in v["values"]:
            if x != base[v["name"]]:
                out.append((v["name"], {v["name"]: x}))
    return out


def _grid_designs(vary: list[dict]) -> list[tuple[str, dict]]:
    names = [v["name"] for v in vary]
    return [("", dict(zip(names, combo))) for combo in itertools.product(*(v["values"] for v in vary))]


def _sample_designs(sample: dict) -> list[tuple[str, dict]]:
    names = list(sample["ranges"])
    n, d = sample["n"], len(names)
    if sample["method"] == "lhs":
        from scipy.stats import qmc

        try:
            u = qmc.LatinHypercube(d=d, rng=np.random.default_rng(sample["seed"])).random(n)
        except TypeError:  # scipy < 1.15
            u = qmc.LatinHypercube(d=d, seed=np.random.default_rng(sample["seed"])).random(n)
    else:
        u = np.random.default_rng(sample["seed"]).random((n, d))
    cols = {}
    for j, k in enumerate(names):
        lo, hi = sample["ranges"][k]
        if k == "seed":
            cols[k] = [int(min(hi, lo + math.floor(x * (hi - lo + 1)))) for x in u[:, j]]
        else:
            cols[k] = (lo + u[:, j] * (hi - lo)).tolist()
    return [("", {k: cols[k][i] for k in names}) for i in range(n)]
