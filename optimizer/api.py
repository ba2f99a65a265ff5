"""The Python API: ``qcar.simulate``, ``qcar.optimize``, ``qcar.pareto``, ``qcar.run_study``.

Each call builds a :class:`optimizer.spec.ProblemSpec` (the same one the
command line and the TOML files build), so it accepts and rejects exactly what
they do, and returns a result object:

* :class:`Simulation`: ``.metrics`` (``metrics.json``), ``.to_frame()``
  (``timeseries.csv`` as a pandas DataFrame), ``.plot()``;
* :class:`OptimizationResult`: the ``optimum.json`` document as a dict with
  attribute access, in the spirit of :class:`scipy.optimize.OptimizeResult`
  (``.status``, ``.success``, ``.parameters``, ``.nominal``, ``.objective``,
  ``.verification``), plus ``.to_dict()`` and ``.save(dir)``;
* :class:`Front`: ``.to_frame()`` (``pareto.csv``), ``.to_dict()``, ``.save(dir)``;
* :class:`StudyResult`: ``.status``, ``.counts``, ``.out``, ``.to_frame()`` (``cases.csv``).

Every value is SI (the scenario's speed is ``speed_kmh``, in km/h, as in files).
Bad input raises :class:`optimizer.errors.UsageError` (or the models' own
parameter, scenario and road errors), with the message the CLI prints.
"""
from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from qcar.models.metrics import metrics_document
from qcar.models.scenario import Scenario
from qcar.models.simulate import Simulation as _Simulation
from qcar.models.simulate import simulate as _simulate
from qcar.models.vehicle import DEFAULT_MODEL

from .collocation import Grid
from .driver import optimize as run_driver
from .methods import grid_of
from .output import versions
from .problem import DesignProblem, resolve
from .spec import SCENARIO_FIELDS, ProblemSpec
from .writers import optimum_document, record, timeseries_columns, write_optimize_files

__all__ = ["Front", "OptimizationResult", "Simulation", "StudyResult", "optimize", "pareto",
           "run_study", "simulate"]


def _spec(model, parameters, scenario, scenario_fields, **keys) -> ProblemSpec:
    """The validated spec of an API call; ``scenario_fields`` (road=..., speed_kmh=...)
    update ``scenario`` (a Scenario or a mapping of its fields)."""
    unknown = [k for k in scenario_fields if k not in SCENARIO_FIELDS]
    if unknown:
        from .errors import UsageError, suggest

        raise UsageError(f"unknown argument '{unknown[0]}'{suggest(unknown[0], SCENARIO_FIELDS)}")
    sc: Any = scenario if scenario is not None else {}
    if scenario_fields:
        sc = {**(sc.to_dict() if isinstance(sc, Scenario) else dict(sc)), **scenario_fields}
    return ProblemSpec(model=model, parameters=dict(parameters or {}), scenario=sc, **keys).validate()


def _grid_keys(grid: Grid | Mapping[str, Any] | None) -> dict[str, Any]:
    """A Grid or a mapping ``{"intervals_per_s": ..., "degree": ...}`` as the spec's ``grid``."""
    if grid is None:
        return {}
    if isinstance(grid, Grid):
        return {"intervals_per_s": grid.intervals_per_s, "degree": grid.degree}
    return dict(grid)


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
    raw : models.simulate.Simulation
        The simulator's own result (arrays with a leading design axis).
    """

    def __init__(self, raw: _Simulation, index: int = 0) -> None:
        self.raw, self.index = raw, index
        self.t = raw.t
        self.signals = {k: v[index] for k, v in raw.signals.items()}
        self.model, self.scenario = raw.model, raw.scenario
        self.parameters = {k: float(v if getattr(v, "ndim", 0) == 0 else v[index])
                           for k, v in raw.params.items()}

    @property
    def metrics(self) -> dict[str, Any]:
        """The ``metrics.json`` document (SI), with its provenance record."""
        doc = metrics_document(self.raw, self.index)
        doc.update(record(self.model, self.parameters, self.scenario))
        return doc

    def to_frame(self):
        """``timeseries.csv`` as a pandas DataFrame (SI columns)."""
        import pandas as pd  # deferred: pandas is needed only here

        return pd.DataFrame(timeseries_columns(self.raw, self.index))

    def plot(self, signals: tuple[str, ...] = ("seat_acc", "seat_wacc"), ax=None):
        """Signals against time on ``ax`` (a new figure if None); returns the figure."""
        from qcar.models.vehicle import OUTPUT_UNITS

        from . import plots

        if ax is None:
            fig, ax = plots.subplots(figsize=(7, 3.4))
            fig.set_layout_engine("tight")  # fig.savefig() keeps the axis labels inside the image
        else:
            fig = ax.figure
        for name in signals:
            ax.plot(self.t, self.signals[name], lw=0.9, label=name)
        units = {OUTPUT_UNITS.get(s, "m/s^2") for s in signals}
        ax.set_xlabel("time t (s)")
        ax.set_ylabel(", ".join(signals) + f" ({', '.join(sorted(units))})")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
        return fig

    def __repr__(self) -> str:
        m = self.metrics
        return (f"Simulation({self.model.name}, {self.scenario.road} at {self.scenario.speed_kmh:g} km/h "
                f"for {self.scenario.duration_s:g} s: a_w = {m['seat']['wrms']:.4g} m/s^2)")


def simulate(model: str = DEFAULT_MODEL, parameters: Mapping[str, float] | None = None,
             scenario: Scenario | Mapping[str, Any] | None = None, **scenario_fields: Any) -> Simulation:
    """Simulate one design with the exact LTI stepper, as ``qcar simulate`` does.

    Parameters
    ----------
    model : str
        A model name (default the paper's 3-DOF car with seat).
    parameters : mapping, optional
        Vehicle parameter overrides (SI: kg, N/m, N s/m).
    scenario : Scenario or mapping, optional
        The scenario (default the paper's: ISO 8608 class C, 40 km/h, 4 s).
    **scenario_fields
        ``road``, ``speed_kmh`` (km/h), ``duration_s`` (s), ``seed``, ``dt`` (s),
        ``lead_in_s`` (s), over ``scenario``.
    """
    spec = _spec(model, parameters, scenario, scenario_fields)
    mdl = spec.vehicle()
    return Simulation(_simulate(mdl, mdl.params(spec.parameters), spec.make_scenario()))


# --------------------------------------------------------------------------- optimize
class OptimizationResult(dict):
    """The ``optimum.json`` document, as a dict with attribute access.

    Like :class:`scipy.optimize.OptimizeResult`, every key is also an
    attribute (``res.status``, ``res.parameters``, ``res.objective``,
    ``res.verification``, ``res.constraints``, ...). ``parameters`` is None
    unless the status is ``optimal``: nothing else may look like an optimum
    (the solver's last point is ``last_iterate``).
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

    def save(self, out_dir: str | Path) -> Path:
        """Write the files ``qcar optimize`` writes into ``out_dir``; returns the folder."""
        if self._result is None:
            raise ValueError("this result holds no simulations to write (it was loaded, not computed)")
        from .output import OutputDir

        with OutputDir(out_dir) as out:
            write_optimize_files(out, self._result, self.to_dict())
            return out.commit()

    def __repr__(self) -> str:
        obj = self["objective"]
        return (f"OptimizationResult(status={self['status']!r}, objective {obj['name']} "
                f"{obj['nominal']:.5g} -> {obj['optimal']}, parameters={self['parameters']})")

    def __reduce__(self):  # pickles as its document (the simulations stay behind)
        return (OptimizationResult, (dict(self),))


def optimize(model: str = DEFAULT_MODEL, parameters: Mapping[str, Any] | None = None,
             scenario: Scenario | Mapping[str, Any] | None = None, objective: str = "wrms",
             design: tuple[str, ...] | list[str] | str | None = None,
             bounds: Mapping[str, Any] | None = None, limits: Mapping[str, Any] | None = None,
             method: str = "collocation", grid: Grid | Mapping[str, Any] | None = None,
             statistic: str = "record", sigma: float = 3.0, validate: int = 10,
             scenarios: list | None = None, aggregate: str = "mean",
             **scenario_fields: Any) -> OptimizationResult:
    """Solve one design problem, as ``qcar optimize`` does.

    Parameters
    ----------
    model : str
        A model name (:data:`models.vehicle.MODELS`); default the paper's car.
    parameters : mapping, optional
        Vehicle overrides (SI) of the starting design.
    scenario : Scenario or mapping, optional
        Default: the paper's; ``**scenario_fields`` (``duration_s=1.0``, ...) update it.
    objective : str
        ``wrms``, ``vdv``, ``rms``, ``tire-load`` or ``weighted:NAME=W,...``.
    design : sequence or str, optional
        Tuned parameters (default: every tunable parameter of the model).
    bounds : mapping, optional
        ``name -> (lo, hi)`` in SI units (default 0.5x-2x nominal).
    limits : mapping, optional
        ``constraint -> absolute limit`` (default: the nominal design's own peaks).
    method : {"collocation", "shooting"}
    grid : Grid or mapping, optional
        Collocation grid: ``{"intervals_per_s": 150, "degree": 3}`` by default.
    statistic : {"record", "stationary"}
        Measures on the scenario's record, or stationary (Lyapunov) on its
        ISO 8608 road; a stationary problem is solved by the Lyapunov NLP.
    sigma : float
        K of ``K sigma <= limit`` for peak limits (stationary only).
    validate : int
        Unseen road seeds on which a record optimum is checked (0 = off).
    scenarios : list of dict, optional
        Load cases (``[[scenarios]]`` entries, see :mod:`optimizer.scenarios`).
    aggregate : {"mean", "max"}
        Weighted mean or worst case of the load cases' objectives.

    Returns
    -------
    OptimizationResult
        ``status`` "optimal", "infeasible" or "failed".

    Raises
    ------
    optimizer.errors.UsageError
        On bad options (the messages of the command line).
    """
    spec = _spec(model, parameters, scenario, scenario_fields, objective=objective, design=design,
                 bounds=dict(bounds or {}), limits=dict(limits or {}), method=method,
                 grid=_grid_keys(grid), statistic=statistic, sigma=sigma,
                 scenarios=None if scenarios is None else list(scenarios), aggregate=aggregate)
    prob = resolve(spec)
    res = run_driver(prob, method=spec.method, grid=grid_of(spec.grid),
                     validate=validate if prob.statistic == "record" else 0)
    return OptimizationResult(optimum_document(res, versions()), res)


# --------------------------------------------------------------------------- pareto
class Front:
    """A trade-off front (``qcar pareto``): its points, verified, dominated ones flagged.

    Attributes
    ----------
    points : list
        Every point (:class:`optimizer.pareto.front.Point`), by increasing limit.
    front : list
        The verified, non-dominated points.
    raw : optimizer.pareto.front.Front
        The sweep's own result.
    """

    def __init__(self, raw) -> None:
        self.raw = raw
        self.points = raw.points
        self.front = raw.front

    @property
    def status(self) -> str:
        """``complete``, ``partial``, ``infeasible`` or ``failed`` (as ``pareto.json``)."""
        from .pareto.front import front_status

        return front_status(self.raw)

    def to_frame(self):
        """``pareto.csv`` as a pandas DataFrame (one row per point, SI)."""
        import pandas as pd  # deferred: pandas is needed only here

        from .pareto.writers import csv_columns, rows

        return pd.DataFrame(rows(self.raw), columns=csv_columns())

    def to_dict(self) -> dict[str, Any]:
        """The ``pareto.json`` document."""
        from .pareto.writers import document

        return document(self.raw, versions())

    def save(self, out_dir: str | Path) -> Path:
        """Write ``pareto.csv``, ``pareto.json`` and ``pareto.png`` into ``out_dir``."""
        from .pareto.writers import write

        return write(self.raw, out_dir, versions())

    def __repr__(self) -> str:
        return (f"Front({self.raw.tradeoff}: {len(self.front)} of {len(self.points)} points on the "
                f"front, status {self.status!r})")


def pareto(tradeoff: str, points: int = 15, range: tuple[float, float] | None = None,  # noqa: A002
           jobs: int | None = None, model: str = DEFAULT_MODEL,
           parameters: Mapping[str, Any] | None = None,
           scenario: Scenario | Mapping[str, Any] | None = None, objective: str = "wrms",
           design: tuple[str, ...] | list[str] | str | None = None,
           bounds: Mapping[str, Any] | None = None, limits: Mapping[str, Any] | None = None,
           grid: Grid | Mapping[str, Any] | None = None, method: str | None = None,
           **scenario_fields: Any) -> Front:
    """The trade-off front of the objective against constraint ``tradeoff``, as ``qcar pareto``.

    ``points``, ``range`` (``(lo, hi)`` in the trade-off's unit; default found
    automatically), ``jobs`` and ``method`` (``"shooting"``, the default for one
    record, ``"collocation"`` or ``"nsga2"``; a ``grid`` means collocation) as the command's
    options; the other arguments as :func:`optimize`.
    """
    from .pareto.methods import compute_front
    from .pareto.settings import check_settings

    tradeoff, points, rng = check_settings(tradeoff, points, range, model, limits)
    spec = _spec(model, parameters, scenario, scenario_fields, objective=objective, design=design,
                 bounds=dict(bounds or {}), limits=dict(limits or {}), grid=_grid_keys(grid))
    return Front(compute_front(resolve(spec), tradeoff, points, rng, method, grid_of(spec.grid), jobs=jobs,
                               grid_given=grid is not None))


# --------------------------------------------------------------------------- study
class StudyResult:
    """A finished study (``qcar study``): its record and its folder."""

    def __init__(self, doc: dict[str, Any]) -> None:
        self.doc = doc
        self.out = Path(doc["out"])
        self.status = doc["status"]
        self.counts = doc["counts"]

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

    ``out`` defaults to ``results/<name>/``; ``jobs``, ``scheduler`` (a Dask
    address), ``resume`` and ``quiet`` as the command's options.
    """
    from .study import load_study
    from .study import run_study as run

    return StudyResult(run(load_study(path), out=out, jobs=jobs, scheduler=scheduler, resume=resume,
                           quiet=quiet))


def problem(model: str = DEFAULT_MODEL, **keys: Any) -> DesignProblem:
    """The resolved :class:`optimizer.problem.DesignProblem` of the same arguments as
    :func:`optimize` (for the methods of :mod:`optimizer.methods`)."""
    fields = {k: keys.pop(k) for k in list(keys) if k in SCENARIO_FIELDS}
    return resolve(_spec(model, keys.pop("parameters", None), keys.pop("scenario", None), fields, **keys))
