"""The Python API: ``qcar.simulate``, ``qcar.optimize``, ``qcar.pareto``, ``qcar.run_study``.

Each call builds a :class:`optimizer.formulation.spec.ProblemSpec` (the same one the
command line and the TOML files build), so it accepts and rejects exactly what
they do, and returns a result object:

* :class:`Simulation`: ``.metrics`` (``metrics.json``), ``.to_frame()``
  (``timeseries.csv`` as a pandas DataFrame), ``.plot()``, ``.save(dir)``;
* :class:`OptimizationResult`: the ``optimum.json`` document as a dict with
  attribute access, in the spirit of :class:`scipy.optimize.OptimizeResult`
  (``.status``, ``.success``, ``.parameters``, ``.nominal``, ``.objective``,
  ``.verification``), plus ``.to_frame()``, ``.to_dict()`` and ``.save(dir)``;
* :class:`Front`: ``.to_frame()`` (``pareto.csv``), ``.to_dict()``, ``.save(dir)``;
* :class:`StudyResult`: ``.status``, ``.counts``, ``.out``, ``.to_frame()`` (``cases.csv``).

Every result carries ``.warnings``, the validity records its files hold
(:mod:`models.validity`), and each finding is also raised as a
:func:`warnings.warn` of category :class:`models.validity.ValidityWarning`
(``qcar.ValidityWarning``), as the command line prints it on stderr.

Every value is SI (the scenario's speed is ``speed_kmh``, in km/h, as in files).
Every argument is checked before any work, by the checks the command line
uses: bad input raises a :class:`optimizer.formulation.errors.UsageError` (``qcar.UsageError``;
the models' parameter, scenario and road errors are subclasses of it) with the
message the CLI prints.
"""
from __future__ import annotations

import os
import warnings as _warnings
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from qcar.models import validity
from qcar.models.control import check_simulable
from qcar.models.linear import Simulation as _Simulation
from qcar.models.nonlinear import NONLINEAR_PARAMETERS
from qcar.models.nonlinear import simulate as _simulate
from qcar.models.scenario import Scenario

from .commands.optimize import findings as optimize_findings
from .commands.simulate import document as simulation_document
from .formulation.errors import UsageError, suggest
from .formulation.options import check_jobs
from .formulation.problem import resolve
from .formulation.spec import SCENARIO_FIELDS, ProblemSpec
from .optimization.driver import optimize as run_driver
from .outputs.output import versions
from .outputs.writers import optimum_document, timeseries_columns, write_optimize_files
from .solvers.collocation import Grid
from .solvers.methods import grid_of

__all__ = ["Front", "OptimizationResult", "Simulation", "StudyResult", "optimize", "pareto",
           "run_study", "simulate"]

#: Significant digits of the numbers in the results' reprs.
REPR_DIGITS = 5


def _num(value: Any) -> str:
    """A number of a repr: :data:`REPR_DIGITS` significant digits (``-`` for None)."""
    return "-" if value is None else f"{value:.{REPR_DIGITS}g}"


def _warn(findings, stacklevel: int = 3) -> None:
    """Each validity finding as a :class:`ValidityWarning` (the CLI's stderr lines)."""
    for f in findings:
        _warnings.warn(f.message, validity.ValidityWarning, stacklevel=stacklevel)


def _spec(model: Any, parameters: Any, scenario: Any, scenario_fields: Mapping[str, Any],
          damper_curve: Any = None, run: Mapping[str, Any] | None = None, **keys: Any) -> ProblemSpec:
    """The validated spec of an API call, its travel limits (``rattle_space``, m) among them.

    ``scenario_fields`` (road=..., speed_kmh=...) update ``scenario`` (a
    Scenario or a mapping of its fields); a key given as None takes the
    spec's default. Every check is the config files' and the command line's:
    :meth:`ProblemSpec.from_mapping` (keys and types), then
    :meth:`ProblemSpec.validate` (values). ``damper_curve`` (a CSV file's path, or the pair
    ``(velocities, forces)``) is the ``damper_curve`` parameter. ``run``: the run's settings,
    which are no keys of a file (``validation_seeds``).
    """
    unknown = [k for k in scenario_fields if k not in SCENARIO_FIELDS]
    if unknown:
        raise UsageError(f"unknown argument '{unknown[0]}'{suggest(unknown[0], SCENARIO_FIELDS)}")
    sc = scenario.to_dict() if isinstance(scenario, Scenario) else ({} if scenario is None else scenario)
    if scenario_fields and isinstance(sc, Mapping):
        sc = {**sc, **scenario_fields}
    if damper_curve is not None:
        if not isinstance(parameters, (Mapping, type(None))):
            raise UsageError(f"parameters must be a mapping of name to value, got {parameters!r}")
        if parameters and "damper_curve" in parameters:
            raise UsageError("the damper table is given twice (damper_curve and parameters['damper_curve'])")
        if isinstance(damper_curve, (str, os.PathLike)):
            from .formulation.dampercurve import read

            damper_curve = read(damper_curve)
        parameters = {**(parameters or {}), "damper_curve": damper_curve}
    data = {"parameters": {} if parameters is None else parameters, "scenario": sc,
            **{k: v for k, v in {"model": model, **keys}.items() if v is not None}}
    if isinstance(data.get("scenarios"), tuple):
        data["scenarios"] = list(data["scenarios"])
    return replace(ProblemSpec.from_mapping(data), **(run or {})).validate()


def _grid_keys(grid: Any) -> Any:
    """A Grid as the spec's ``grid`` mapping; anything else as given (checked by the spec)."""
    if isinstance(grid, Grid):
        return {"intervals_per_s": grid.intervals_per_s, "degree": grid.degree}
    return grid


# --------------------------------------------------------------------------- simulate
class Simulation:
    """One design's exact simulation over one scenario.

    Attributes
    ----------
    t : ndarray
        Time (s), 0..duration.
    signals : dict of ndarray
        Every output signal of the design (SI), by its ``timeseries.csv`` name.
    model, parameters, scenario
        What was simulated.
    warnings : list of dict
        The validity records of ``metrics.json`` (tyre lift-off, travel,
        aliasing), empty when the run is valid.
    findings : list of models.validity.Finding
        The same, as the records' objects.
    raw : models.linear.Simulation
        The simulator's own result (arrays with a leading design axis).
    """

    def __init__(self, raw: _Simulation, index: int = 0, rattle: Mapping[str, float] | None = None) -> None:
        self.raw, self.index = raw, index
        self.t = raw.t
        self.signals = {k: v[index] for k, v in raw.signals.items()}
        self.model, self.scenario = raw.model, raw.scenario
        own = (*raw.model.parameters, *NONLINEAR_PARAMETERS)  # not a control law's gains
        self.parameters = {k: (v if k == "damper_curve" else float(v if np.ndim(v) == 0 else v[index]))
                           for k, v in raw.params.items() if k in own}
        self._doc, self.findings = simulation_document(raw, self.parameters, rattle, index)
        self.warnings = self._doc["warnings"]

    @property
    def metrics(self) -> dict[str, Any]:
        """The ``metrics.json`` document (SI), with its provenance record and ``warnings``."""
        import copy

        return copy.deepcopy(self._doc)

    def to_frame(self):
        """``timeseries.csv`` as a pandas DataFrame (SI columns)."""
        import pandas as pd  # deferred: pandas is needed only here

        return pd.DataFrame(timeseries_columns(self.raw, self.index))

    def plot(self, signals: str | tuple[str, ...] | list[str] = ("seat_acc", "seat_wacc"), ax=None):
        """Signals against time on ``ax`` (a new figure if None); returns the figure.

        ``signals`` is one name or several, of :attr:`signals` (``timeseries.csv``'s columns).
        """
        from qcar.models.vehicle import OUTPUT_UNITS

        from .outputs import plots

        names = (signals,) if isinstance(signals, str) else signals
        try:
            names = tuple(names)
        except TypeError:
            raise UsageError(f"signals must be names of {', '.join(self.signals)}, got {signals!r}") from None
        if not names:
            raise UsageError(f"signals must name at least one of {', '.join(self.signals)}")
        for name in names:
            if not isinstance(name, str) or name not in self.signals:
                raise UsageError(f"unknown signal '{name}'{suggest(name, self.signals)}")
        if ax is None:
            fig, ax = plots.subplots(figsize=(7, 3.4))
            fig.set_layout_engine("tight")  # fig.savefig() keeps the axis labels inside the image
        else:
            fig = ax.figure
        for name in names:
            ax.plot(self.t, self.signals[name], lw=0.9, label=name)
        units = {OUTPUT_UNITS.get(s, "m/s^2") for s in names}
        ax.set_xlabel("time t (s)")
        ax.set_ylabel(", ".join(names) + f" ({', '.join(sorted(units))})")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
        return fig

    def save(self, out_dir: str | Path, overwrite: bool = False) -> Path:
        """Write the files ``qcar simulate`` writes (``timeseries.csv``, ``metrics.json``,
        the plots) into ``out_dir``; returns the folder."""
        from .commands.simulate import write_files
        from .outputs.output import OutputDir

        _check_out(out_dir, overwrite)
        if self.index != 0:
            raise UsageError("only a one-design simulation can be saved")
        with OutputDir(out_dir, overwrite) as out:
            write_files(out, self.raw, self._doc)
            return out.commit()

    def __repr__(self) -> str:
        return (f"Simulation({self.model.name}, {self.scenario.road} at {self.scenario.speed_kmh:g} km/h "
                f"for {self.scenario.duration_s:g} s: a_w = {_num(self._doc['seat']['wrms'])} m/s^2"
                + (f", {len(self.warnings)} warning(s)" if self.warnings else "") + ")")


def _check_out(out_dir: Any, overwrite: Any) -> None:
    """A folder argument: a path (str or os.PathLike) and a boolean ``overwrite``."""
    if not isinstance(out_dir, (str, os.PathLike)):
        raise UsageError(f"out must be a folder path, got {out_dir!r}")
    if not isinstance(overwrite, bool):
        raise UsageError(f"overwrite must be true or false, got {overwrite!r}")


def simulate(model: str | None = None, parameters: Mapping[str, Any] | None = None,
             scenario: Scenario | Mapping[str, Any] | None = None, control: Any = None,
             damper_curve: Any = None, **scenario_fields: Any) -> Simulation:
    """Simulate one design exactly, as ``qcar simulate`` does: a linear car with the exact LTI
    stepper, a car with nonlinear elements with the event-located exact stepper.

    Parameters
    ----------
    model : str
        A model name (default the paper's 3-DOF car with seat).
    parameters : mapping, optional
        Vehicle parameter overrides (SI: kg, N/m, N s/m), the nonlinear elements'
        parameters (``b2_rebound``, ``stop_gap_compression``, ``tire_lift_off``,
        ``arm_length``, ...; ``qcar model`` lists them) and the travel limits
        ``rattle_space`` / ``seat_rattle_space`` (m) to check, as ``--set`` takes them.
    damper_curve : str, path or pair of sequences, optional
        A measured damper curve replacing ``b2 v``: a CSV file ``velocity,force`` (m/s, N),
        as ``--damper-curve`` takes it, or the table ``(velocities, forces)`` itself.
    scenario : Scenario or mapping, optional
        The scenario (default the paper's: ISO 8608 class C, 40 km/h, 4 s).
    control : str or models.control.ControlSpec, optional
        The control law, as ``--control`` takes it (default ``passive``).
    **scenario_fields
        ``road``, ``speed_kmh`` (km/h), ``duration_s`` (s), ``seed``, ``dt`` (s),
        ``lead_in_s`` (s), over ``scenario``.

    Returns
    -------
    Simulation
        Its ``warnings`` are also raised as :class:`ValidityWarning`.

    Raises
    ------
    UsageError
        Bad input, with the command line's message, before any simulation.
    NonFiniteResult
        A metric overflowed (the command line's exit status 1).
    """
    spec = _spec(model, parameters, scenario, scenario_fields, damper_curve, control=control)
    rattle = spec.rattle
    check_simulable(spec.control)
    mdl = spec.vehicle()
    sim = Simulation(_simulate(mdl, mdl.car_params(spec.parameters), spec.make_scenario(),
                               control=spec.control), rattle=rattle)
    _warn(sim.findings)
    return sim


# --------------------------------------------------------------------------- optimize
class OptimizationResult(dict):
    """The ``optimum.json`` document, as a dict with attribute access.

    Like :class:`scipy.optimize.OptimizeResult`, every key is also an
    attribute (``res.status``, ``res.parameters``, ``res.objective``,
    ``res.verification``, ``res.constraints``, ``res.warnings``, ...).
    ``parameters`` is None unless the status is ``optimal``: nothing else may
    look like an optimum (the solver's last point is ``last_iterate``).
    """

    def __init__(self, doc: dict[str, Any], result=None) -> None:
        super().__init__(doc)
        self._result = result

    def __getattr__(self, name: str) -> Any:
        try:
            return self[name]
        except KeyError:
            raise AttributeError(name) from None

    @property
    def success(self) -> bool:
        """True only for status ``optimal`` (converged and verified by re-simulation)."""
        return self["status"] == "optimal"

    @property
    def nominal(self) -> dict[str, Any]:
        """The starting (nominal) design: its parameters, objective and measures."""
        return {"parameters": dict(self["nominal_parameters"]), "objective": self["objective"]["nominal"],
                "measures": dict(self["measures"]["nominal"])}

    @property
    def simulation(self) -> Simulation | None:
        """The optimum's exact simulation (the verification's own), or None if not optimal."""
        if self._result is None or not self.success:
            return None
        return Simulation(self._result.simulation)

    def to_dict(self) -> dict[str, Any]:
        """The ``optimum.json`` document (plain values)."""
        return dict(self)

    def to_frame(self):
        """Nominal against optimal as a pandas DataFrame: one row per quantity (the objective,
        each tuned parameter, each constraint) with ``unit``, ``nominal``, ``optimal`` (the
        solver's last point when not optimal) and ``change_pct`` (%)."""
        import pandas as pd  # deferred: pandas is needed only here

        ok = self.success
        last = self.get("last_iterate") or {}
        obj = self["objective"]
        params = self["parameters"] if ok else last.get("parameters", {})
        from qcar.models.parameters import UNITS

        rows = [("objective " + obj["name"], obj["unit"], obj["nominal"],
                 obj["optimal"] if ok else last.get("objective"))]
        rows += [(n, UNITS[n], self["nominal_parameters"][n], params.get(n)) for n in self["design"]]
        rows += [(c["name"], c["unit"], c["nominal"],
                  c["optimal"] if ok else last.get("constraints", {}).get(c["name"]))
                 for c in self["constraints"]]
        frame = pd.DataFrame(rows, columns=["quantity", "unit", "nominal", "optimal"]).set_index("quantity")
        frame["change_pct"] = [None if b is None or not a else 100.0 * (b / a - 1.0)
                               for a, b in zip(frame["nominal"], frame["optimal"])]
        return frame

    def save(self, out_dir: str | Path, overwrite: bool = False) -> Path:
        """Write the files ``qcar optimize`` writes into ``out_dir``; returns the folder."""
        if self._result is None:
            raise ValueError("this result holds no simulations to write (it was loaded, not computed)")
        from .outputs.output import OutputDir

        _check_out(out_dir, overwrite)
        with OutputDir(out_dir, overwrite) as out:
            write_optimize_files(out, self._result, self.to_dict())
            return out.commit()

    def __repr__(self) -> str:
        obj = self["objective"]
        params = self["parameters"]
        shown = None if params is None else "{" + ", ".join(f"{k!r}: {_num(v)}" for k, v in params.items()) \
            + "}"
        warn = self.get("warnings") or []
        return (f"OptimizationResult(status={self['status']!r}, objective {obj['name']} "
                f"{_num(obj['nominal'])} -> {_num(obj['optimal'])}, parameters={shown}"
                + (f", {len(warn)} warning(s)" if warn else "") + ")")

    def __reduce__(self):  # pickles as its document (the simulations stay behind)
        return (OptimizationResult, (dict(self),))


def optimize(model: str | None = None, parameters: Mapping[str, Any] | None = None,
             scenario: Scenario | Mapping[str, Any] | None = None, objective: str | None = None,
             design: tuple[str, ...] | list[str] | str | None = None,
             bounds: Mapping[str, Any] | None = None, limits: Mapping[str, Any] | None = None,
             method: str | None = None, grid: Grid | Mapping[str, Any] | None = None,
             statistic: str | None = None, sigma: float | None = None, validate: int | None = None,
             scenarios: list | None = None, aggregate: str | None = None, control: Any = None,
             damper_curve: Any = None,
             **scenario_fields: Any) -> OptimizationResult:
    """Solve one design problem, as ``qcar optimize`` does.

    An argument left None takes the command line's default.

    Parameters
    ----------
    model : str
        A model name (:data:`models.vehicle.MODELS`); default the paper's car.
    parameters : mapping, optional
        Vehicle overrides (SI) of the starting design, and the travel limits
        ``rattle_space`` / ``seat_rattle_space`` (m) to check, as ``--set`` takes them.
    scenario : Scenario or mapping, optional
        Default: the paper's; ``**scenario_fields`` (``duration_s=1.0``, ...) update it.
    objective : str, optional
        ``wrms`` (default), ``vdv``, ``rms``, ``tire-load`` or ``weighted:NAME=W,...``.
    design : sequence or str, optional
        Tuned parameters (default: every tunable parameter of the model).
    bounds : mapping, optional
        ``name -> (lo, hi)`` in SI units (default 0.5x-2x nominal).
    limits : mapping, optional
        ``constraint -> absolute limit`` (default: the nominal design's own peaks).
    method : {"collocation", "shooting"}, optional
        Default collocation (the stationary statistic: its Lyapunov NLP).
    grid : Grid or mapping, optional
        Collocation grid: ``{"intervals_per_s": 150, "degree": 3}`` by default.
    statistic : {"record", "stationary"}, optional
        Measures on the scenario's record (default), or stationary (Lyapunov) on
        its ISO 8608 road; a stationary problem is solved by the Lyapunov NLP.
    sigma : float, optional
        K of ``K sigma <= limit`` for peak limits (stationary only; default 3).
    validate : int, optional
        Unseen road seeds on which a record optimum is checked, 0..1000
        (default 10; 0 = off; the stationary statistic takes none).
    scenarios : list of dict, optional
        Load cases (``[[scenarios]]`` entries, see :mod:`optimizer.formulation.scenarios`).
    aggregate : {"mean", "max"}, optional
        Weighted mean (default) or worst case of the load cases' objectives.
    control : str or models.control.ControlSpec, optional
        The control law, as ``--control`` takes it (default ``passive``).
    damper_curve : str, path or pair of sequences, optional
        A measured damper curve, as :func:`simulate` takes it.

    Returns
    -------
    OptimizationResult
        ``status`` "optimal", "infeasible" or "failed"; its ``warnings`` are also
        raised as :class:`ValidityWarning`.

    Raises
    ------
    optimizer.formulation.errors.UsageError
        On bad options (the messages of the command line), before any solve.
    """
    spec = _spec(model, parameters, scenario, scenario_fields, damper_curve,
                 run={"validation_seeds": validate}, objective=objective, design=design,
                 bounds=bounds, limits=limits, method=method, grid=_grid_keys(grid),
                 statistic=statistic, sigma=sigma, scenarios=scenarios, aggregate=aggregate,
                 control=control)
    from .optimization import bound as active_bound  # the clairvoyant bound: its own solve

    prob = resolve(spec, bound=True)
    if active_bound.is_bound(prob):
        res = active_bound.solve(prob, grid=grid_of(spec.grid))
    else:
        res = run_driver(prob, method=spec.method, grid=grid_of(spec.grid), validate=spec.validation_seeds)
    doc = optimum_document(res, versions())
    found = optimize_findings(res.problem, doc, spec.rattle)
    doc["warnings"] = validity.records(found)
    _warn(found)
    return OptimizationResult(doc, res)


# --------------------------------------------------------------------------- pareto
class Front:
    """A trade-off front (``qcar pareto``): its points, verified, dominated ones flagged.

    Attributes
    ----------
    points : list
        Every point (:class:`optimizer.pareto.front.Point`), by increasing limit.
    front : list
        The verified, non-dominated points.
    warnings : list of dict
        The validity records of ``pareto.json``.
    findings : list of models.validity.Finding
        The same, as the records' objects.
    raw : optimizer.pareto.front.Front
        The sweep's own result.
    """

    def __init__(self, raw) -> None:
        from .pareto.writers import findings

        self.raw = raw
        self.points = raw.points
        self.front = raw.front
        self.findings = findings(raw)
        self.warnings = validity.records(self.findings)

    @property
    def status(self) -> str:
        """``complete``, ``partial``, ``infeasible`` or ``failed`` (as ``pareto.json``)."""
        from .pareto.front import front_status

        return front_status(self.raw)

    def to_frame(self):
        """``pareto.csv`` as a pandas DataFrame (one row per point, SI)."""
        import pandas as pd  # deferred: pandas is needed only here

        from .pareto.writers import csv_columns, element_columns, rows

        return pd.DataFrame(rows(self.raw), columns=csv_columns(elements=element_columns(self.raw.problem)))

    def to_dict(self) -> dict[str, Any]:
        """The ``pareto.json`` document."""
        from .pareto.writers import document

        return document(self.raw, versions())

    def save(self, out_dir: str | Path, overwrite: bool = False) -> Path:
        """Write the files ``qcar pareto`` writes (``pareto.csv``, ``pareto.json``,
        ``pareto.png``, the report) into ``out_dir``; returns the folder."""
        from .outputs.output import OutputDir
        from .pareto.writers import write

        _check_out(out_dir, overwrite)
        with OutputDir(out_dir, overwrite) as out:
            return write(self.raw, out, versions())

    def __repr__(self) -> str:
        lo, hi = self.raw.range
        return (f"Front({self.raw.tradeoff} {_num(lo)}..{_num(hi)}: {len(self.front)} of {len(self.points)} "
                f"points on the front, status {self.status!r}"
                + (f", {len(self.warnings)} warning(s)" if self.warnings else "") + ")")


def pareto(tradeoff: str, points: int | None = None, range: tuple[float, float] | None = None,  # noqa: A002
           jobs: int | None = None, model: str | None = None,
           parameters: Mapping[str, Any] | None = None,
           scenario: Scenario | Mapping[str, Any] | None = None, objective: str | None = None,
           design: tuple[str, ...] | list[str] | str | None = None,
           bounds: Mapping[str, Any] | None = None, limits: Mapping[str, Any] | None = None,
           grid: Grid | Mapping[str, Any] | None = None, method: str | None = None,
           control: Any = None, damper_curve: Any = None, **scenario_fields: Any) -> Front:
    """The trade-off front of the objective against constraint ``tradeoff``, as ``qcar pareto``.

    ``points`` (default 15), ``range`` (``(lo, hi)`` in the trade-off's unit; default found
    automatically), ``jobs`` (None: 2, or 1 on one CPU; else >= 1) and ``method``
    (``"shooting"``, the default for one record, ``"collocation"`` or ``"nsga2"``;
    a ``grid`` means collocation) as the command's options; the other arguments
    as :func:`optimize`. Every argument is checked before any work; the front's
    ``warnings`` are also raised as :class:`ValidityWarning`.
    """
    from .pareto.methods import compute_front, front_method
    from .pareto.settings import FrontSpec

    jobs = check_jobs(jobs)
    spec = _spec(model, parameters, scenario, scenario_fields, damper_curve, objective=objective,
                 design=design, bounds=bounds, limits=limits, grid=_grid_keys(grid), control=control)
    fs = FrontSpec(tradeoff=tradeoff, points=points, range=range, method=method).validate(
        spec.model, spec.limits, spec.statistic, spec.scenarios is not None)
    prob = resolve(spec)
    chosen = front_method(fs.method, prob, grid is not None)  # the problem's rules, before the sweep
    front = Front(compute_front(prob, fs.tradeoff, fs.points, fs.range, chosen, grid_of(spec.grid), jobs=jobs,
                                grid_given=grid is not None))
    _warn(front.findings)
    return front


# --------------------------------------------------------------------------- study
class StudyResult:
    """A finished study (``qcar study``): its record and its folder.

    ``warnings`` is ``study.json``'s count of cases by validity warning code
    (the codes of each case are in the ``warnings`` column of ``cases.csv``).
    """

    def __init__(self, doc: dict[str, Any]) -> None:
        self.doc = doc
        self.out = Path(doc["out"])
        self.status = doc["status"]
        self.counts = doc["counts"]
        self.warnings = dict(doc.get("warnings") or {})

    def messages(self) -> list[str]:
        """One sentence per warning code, as ``qcar study`` prints them."""
        return [f"{n} of {self.counts['rows']} cases: {code.replace('_', ' ')} (see the warnings "
                "column of cases.csv)" for code, n in self.warnings.items()]

    def to_frame(self):
        """``cases.csv`` (or, for a pareto study, ``pareto.csv``) as a pandas DataFrame."""
        import pandas as pd  # deferred: pandas is needed only here

        name = "pareto.csv" if (self.out / "pareto.csv").is_file() else "cases.csv"
        return pd.read_csv(self.out / name)

    def to_dict(self) -> dict[str, Any]:
        """``study.json``'s content, with the folder and the wall time."""
        return dict(self.doc)

    def __repr__(self) -> str:
        return (f"StudyResult({self.doc['study']['name']}: {self.status}, {self.counts['rows']} rows "
                f"in {self.out})")


def run_study(path: str | Path, out: str | Path | None = None, jobs: int | None = None,
              scheduler: str | None = None, resume: bool = False, quiet: bool = True) -> StudyResult:
    """Load, validate and run a study file (``qcar study``); returns its result.

    ``out`` defaults to ``results/<name>/``; ``jobs`` (None: every core; else
    >= 1), ``scheduler`` (a Dask address), ``resume`` and ``quiet`` as the
    command's options. Every argument is checked before any work.
    """
    from .study import load_study
    from .study import run_study as run

    if not isinstance(path, (str, os.PathLike)):
        raise UsageError(f"the study file must be a path, got {path!r}")
    if out is not None and not isinstance(out, (str, os.PathLike)):
        raise UsageError(f"out must be a folder path, got {out!r}")
    if scheduler is not None and (not isinstance(scheduler, str) or not scheduler.strip()):
        # a blank address was ignored (the study ran locally), as --scheduler '' is refused
        raise UsageError(f"scheduler must be a Dask address such as 'tcp://host:8786', got {scheduler!r}")
    for name, flag in (("resume", resume), ("quiet", quiet)):
        if not isinstance(flag, bool):
            raise UsageError(f"{name} must be true or false, got {flag!r}")
    jobs = check_jobs(jobs)
    result = StudyResult(run(load_study(path), out=out, jobs=jobs, scheduler=scheduler, resume=resume,
                             quiet=quiet))
    for line in result.messages():
        _warnings.warn(line, validity.ValidityWarning, stacklevel=2)
    return result

