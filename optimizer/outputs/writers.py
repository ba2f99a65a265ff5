"""Writers: the files of a result as pure functions of that result.

Nothing here simulates or solves; each function turns values already
computed into text (or a table), so that the same result always gives the
same bytes.
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
from qcar.models.control import SEMI_ACTIVE_PARAMETERS
from qcar.models.control import UNITS as CONTROL_UNITS
from qcar.models.parameters import NONLINEAR_UNITS, curve_arrays
from qcar.models.parameters import UNITS as _LINEAR_UNITS
from qcar.models.vehicle import ARM_OUTPUTS, NONLINEAR_OUTPUTS

from ..formulation.objectives import CONSTRAINTS, OBJECTIVES
from ..solvers.backoff import margins

if TYPE_CHECKING:
    from ..optimization.result import OptimizationRun

#: Float format of every CSV cell: 10 significant digits.
FLOAT_FORMAT = "%.10g"


def fmt(v: Any) -> str:
    """One CSV cell: fixed float format, empty for None/NaN."""
    if v is None:
        return ""
    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        v = float(v)
        if math.isnan(v):
            return ""
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return FLOAT_FORMAT % v
    return " ".join(str(v).split())


#: Column order of ``timeseries.csv``.
TIMESERIES_COLUMNS = ("t", "road", "seat_disp", "seat_vel", "seat_acc", "seat_wacc",
           "body_disp", "body_vel", "body_acc", "body_wacc",
           "wheel_disp", "wheel_vel", "wheel_acc",
           "seat_defl", "susp_defl", "tire_defl", "tire_force")


def timeseries_columns(sim, index: int = 0) -> dict:
    """The ``timeseries.csv`` columns (SI, :data:`TIMESERIES_COLUMNS` order) of design ``index``;
    a car with nonlinear elements adds :data:`models.vehicle.NONLINEAR_OUTPUTS` and, with
    ``arm_length``, :data:`models.vehicle.ARM_OUTPUTS`."""
    cols = {"t": sim.t, "road": sim.road}
    for c in TIMESERIES_COLUMNS[2:]:
        cols[c] = sim.signals[c][index]
    for c in control_columns(sim):
        cols[c] = sim.signals[c][index]
    if any(k in NONLINEAR_UNITS for k in sim.params):  # a car with nonlinear elements (the arm: arm_length)
        for c in NONLINEAR_OUTPUTS + ARM_OUTPUTS:
            if c in sim.signals and c not in cols:
                cols[c] = sim.signals[c][index]
    return cols


def control_columns(sim) -> tuple[str, ...]:
    """The control law's ``timeseries.csv`` columns: ``actuator_force`` (N) for an active law,
    ``damper_force`` (N) and ``damper_c`` (N s/m) for a semi-active one, none for a passive car."""
    control = getattr(sim, "control", None)
    if control is None or control.passive:
        # the active bound's car is the passive one driven by the bound's force (models.linear)
        return ("actuator_force",) if "actuator_force" in sim.signals else ()
    return ("actuator_force",) if control.active else ("damper_force", "damper_c")


def write_csv(columns, path) -> None:
    """CSV of ``columns`` with 10 significant digits, written atomically."""
    from .output import csv_text, write_text

    write_text(path, csv_text(columns))


def record(model, params, scenario) -> dict:
    """The provenance block every result file carries."""
    from .output import versions

    return {"model": model.name, "scenario": scenario.to_dict(),
            "parameters": parameter_record(params), "versions": versions()}


def parameter_record(params) -> dict[str, Any]:
    """Vehicle parameters as recorded (SI): numbers, and a damper table as its pairs
    ``[[v m/s, F N], ...]`` (then without ``b2``, which the table replaces)."""
    table = params.get("damper_curve")
    if table is None:
        return {k: float(v) for k, v in params.items()}
    out = {k: float(v) for k, v in params.items() if k not in ("damper_curve", "b2")}
    out["damper_curve"] = [[float(v), float(f)] for v, f in zip(*curve_arrays(table))]
    return out


def simulator_text(dt: float) -> str:
    """How results are re-simulated, as result files record it."""
    return (f"exact LTI (modal recurrence with first-order hold; matrix exponential for "
            f"near-defective designs), dt = {dt:g} s")


#: Units of every parameter, the nonlinear elements' included.
UNITS = {**_LINEAR_UNITS, **NONLINEAR_UNITS,
         **{k: CONTROL_UNITS[k] for k in SEMI_ACTIVE_PARAMETERS}}  # a semi-active law's tuned gains


def nonlinear_simulator_text(dt: float) -> str:
    """What verified a nonlinear car's design: the event-located exact stepper."""
    return (f"event-located exact stepper (piecewise-linear elements: exact steps between located "
            f"switching events, first-order hold), dt = {dt:g} s")


def optimum_document(res: OptimizationRun, versions: dict[str, str] | None = None) -> dict[str, Any]:
    """The ``optimum.json`` document of a result."""
    prob = res.problem
    nominal_obj = prob.objective_value(prob.nominal)
    unit = OBJECTIVES[prob.objective[0][0]].unit if len(prob.objective) == 1 else "-"
    rel = abs(res.objective_solver - res.objective_resim) / max(abs(res.objective_resim), 1e-300)
    cons = []
    margin = margins(res.resim, prob.limits)
    for c, lim in prob.limits.items():
        m = CONSTRAINTS[c]
        cons.append({
            "name": c, "unit": m.unit, "description": m.help, "limit": lim,
            "limit_source": prob.limit_source[c], "nominal": prob.nominal[c],
            "optimal": res.resim[c], "solver": res.solver_values.get(c),
            "active": res.active[c],
            "rel_error": (abs(res.solver_values[c] - res.resim[c]) / max(res.resim[c], 1e-300)
                          if c in res.solver_values else None),
            "ok": res.resim[c] <= lim * (1 + res.tolerance),
            "margin": margin[c],
        })
    # no wall times here (they are in timings.json): the same inputs give the same bytes
    solver = {"method": res.method, "iterations": res.iterations,
              "nlp_variables": res.nlp_variables, "status": res.solver_status}
    for key in ("grid", "nlp_constraints", "simulations", "backoff_rounds", "backoff",
                "nlp_limits", "result_from", "global"):
        value = getattr(res, "global_search" if key == "global" else key)
        if value is not None:
            solver[key] = value
    if res.method in ("collocation", "lyapunov"):
        from ..solvers.methods import ipopt_options  # deferred: only NLP results need CasADi

        solver["ipopt_options"] = ipopt_options(res.method)
    from ..formulation.bounds import parameters_at_bound

    at_bound = parameters_at_bound(res.values, prob.bounds)
    verification = {"objective_resimulated": res.objective_resim,
                    "objective_solver": res.objective_solver, "rel_error": rel,
                    "constraints_ok": all(c["ok"] for c in cons), "tolerance": res.tolerance,
                    "simulator": simulator_text(prob.scenario.dt)}
    if prob.statistic == "stationary":
        verification["simulator"] = ("numpy Lyapunov equation of models/stationary.py (eigendecomposition), "
                                     "and one exact simulation over a full road period")
        verification["simulation"] = res.simulation_check
    # the model's tunable parameters, then the nonlinear elements' design variables (if any)
    tuned = prob.model.tunable + tuple(n for n in prob.design if n not in prob.model.tunable)
    doc = {
        "status": res.status,
        "message": res.message,
        "objective": {"name": prob.objective_spec, "unit": unit, "nominal": nominal_obj,
                      "optimal": res.objective_resim,
                      "improvement_pct": 100.0 * (1.0 - res.objective_resim / nominal_obj)
                      if nominal_obj else None},
        "parameters": {n: res.values.get(n, prob.base[n]) for n in tuned},
        "nominal_parameters": {n: prob.base[n] for n in tuned},
        "constraints": cons,
        "parameters_at_bound": at_bound,
        "statistic": prob.statistic_record(),
        "verification": verification,
        "solver": solver,
        "design": list(prob.design),
        "bounds": {k: list(v) for k, v in prob.bounds.items()},
        "scenario": prob.scenario.to_dict(),
        "model": prob.model.name,
        "vehicle": parameter_record(prob.base),
        "measures": {"nominal": dict(prob.nominal), "optimal": dict(res.resim)},
    }
    if prob.nonlinear:
        verification["simulator"] = nonlinear_simulator_text(prob.scenario.dt)
    counts = getattr(res.simulation, "counts", None)
    for group in ("stops", "tire"):  # the optimum's stop hits and time off the road (exact)
        if counts and group in counts:
            doc[group] = {k: (int(v[0]) if np.issubdtype(np.asarray(v).dtype, np.integer) else float(v[0]))
                          for k, v in counts[group].items()}
    if prob.statistic == "record":
        doc["validation"] = res.validation
    if res.infeasibility is not None:
        # what the infeasibility search found: the tightest value of a limit out of reach
        doc["infeasibility"] = res.infeasibility
    if res.cases is not None:
        add_cases(doc, res)
    if res.control is not None:
        doc["control"] = dict(res.control)
    if not res.ok:
        # nothing may look like an optimum: the solver's last point is kept apart
        doc["last_iterate"] = {"objective": doc["objective"]["optimal"], "parameters": doc["parameters"],
                               "constraints": {c["name"]: c["optimal"] for c in cons},
                               "parameters_at_bound": at_bound}
        doc["parameters_at_bound"] = None
        doc["objective"]["optimal"] = None
        doc["objective"]["improvement_pct"] = None
        doc["parameters"] = None
        for c in cons:
            c["optimal"] = None
    if versions:
        doc["versions"] = versions
    return doc


def timings(res: OptimizationRun) -> dict[str, Any]:
    """The ``timings.json`` document: wall times (s) of the run, the only
    figures that differ between two runs of the same inputs."""
    doc: dict[str, Any] = {"wall_s": res.wall_s, "build_s": res.build_s}
    for key in ("solve_s", "global_s"):
        if getattr(res, key) is not None:
            doc[key] = getattr(res, key)
    return doc


def improvement_table(doc: dict[str, Any]) -> str:
    """Before/after table of the objective, parameters and constraints.

    For a result that is not optimal the second column is the solver's last
    point, and says so.
    """
    ok = doc["status"] == "optimal"
    last = doc.get("last_iterate") or {}
    label = "optimal" if ok else "last point"
    lines = [f"  {'':<22s} {'nominal':>12s} {label:>12s} {'change':>9s}"]

    from .runreport import signed_pct

    def row(name, a, b, unit=""):
        # None: not known (a failed load-case solve has no aggregate objective at its last point)
        ch = signed_pct(100 * (b / a - 1), 1) if a and b is not None else ""  # never -0.0%
        fa, fb = (f"{v:>12.5g}" if v is not None else f"{'n/a':>12s}" for v in (a, b))
        lines.append(f"  {name:<22s} {fa} {fb} {ch:>9s} {unit}")

    o = doc["objective"]
    row(f"objective {o['name']}", o["nominal"], o["optimal"] if ok else last["objective"], o["unit"])
    params = doc["parameters"] if ok else last["parameters"]
    at_bound = (doc.get("parameters_at_bound") if ok else last.get("parameters_at_bound")) or {}
    for n, v in params.items():
        tag = f" at {at_bound[n]['bound']} bound" if n in at_bound else ""
        row(n, doc["nominal_parameters"][n], v, UNITS[n] + tag)
    for c in doc["constraints"]:
        tag = "active" if (ok and c["active"]) else ("VIOLATED" if not c["ok"] else "")
        val = c["optimal"] if ok else last["constraints"][c["name"]]
        row(f"{c['name']} (<= {c['limit']:.4g})", c["nominal"], val, f"{c['unit']} {tag}")
    return "\n".join(lines)


#: The comparison plots of an optimal run, with the report's captions.
FIGURES = (("seat_acceleration.png", "seat acceleration, nominal and optimal"),
           ("weighted_transmissibility.png", "seat acceleration transmissibility, unweighted and Wk"),
           ("suspension_deflection.png", "suspension deflection with its limit"),
           ("tire_force.png", "dynamic tyre force with its limit and the lift-off line"),
           ("seat_acceleration_psd.png", "seat acceleration PSD, nominal and optimal"),
           ("road_psd.png", "road PSD against its ISO 8608 class"))


def write_comparison_plots(out, nominal, optimal, problem, drawer=None) -> None:
    """Seat acceleration, transmissibility, suspension deflection and tyre force with their limits
    (and the lift-off line), seat acceleration and road PSDs; every legend carries a_w.

    ``drawer`` (:mod:`.figureworker`; None: draw here) gets the problem's plain values
    (model, limits, static wheel load, scenario, the transmissibility's designs), not the problem.
    """
    from .figureworker import Folder, Inline

    drawer = drawer or Inline()
    static = float(problem.model.static_wheel_load(problem.base))
    if problem.nonlinear:  # the frequency response of the car linearised, named so
        from qcar.models.nonlinear import compression_rates

        def one(v):
            return float(np.asarray(v).reshape(-1)[0]) if np.ndim(v) else v

        shown_designs = [(f"{name} (linearised, compression rates)",
                          compression_rates(problem.model, {k: one(v) for k, v in sim.params.items()}))
                         for name, sim in (("nominal", nominal), ("optimal", optimal))]
    else:
        shown_designs = [("nominal", nominal.params), ("optimal", optimal.params)]
    where = out if isinstance(drawer, Inline) else Folder(out.path(""))
    drawer.share(comparison_plots, where, nominal, optimal, problem.model, dict(problem.limits), static,
                 problem.scenario, shown_designs)


def comparison_plots(out, nominal, optimal, model, limits, static: float, scenario, designs,
                     share: tuple[int, int] | None = None) -> None:
    """The figures of :func:`write_comparison_plots` from plain values: ``limits`` by name,
    ``static`` the static wheel load (N), ``designs`` the transmissibility's (label, parameters);
    ``share = (k, n)`` draws figures ``k, k + n, ...`` only (a figure worker's share), None all."""
    from . import figures, plots
    from .figureworker import shared

    t = nominal.t
    word = figures.seat_word(model)
    ln, lo = figures.aw_label("nominal", nominal), figures.aw_label("optimal", optimal)
    susp, tire = limits.get("susp_defl"), limits.get("tire_load")
    drawings = [
        lambda: plots.stacked(out.path("seat_acceleration.png"), t, [
            (f"{word} acceleration (m/s²)", [(ln, nominal.signals["seat_acc"][0]),
                                             (lo, optimal.signals["seat_acc"][0])]),
            ("Wk-weighted (m/s²)", [(ln, nominal.signals["seat_wacc"][0]),
                                    (lo, optimal.signals["seat_wacc"][0])]),
        ], f"{word.capitalize()} acceleration: nominal vs optimal"),
        lambda: figures.with_limits(out.path("suspension_deflection.png"), t,
                                    [(ln, nominal.signals["susp_defl"][0] * 1e3),
                                     (lo, optimal.signals["susp_defl"][0] * 1e3)],
                                    "suspension deflection x2 - x3 (mm)", "Suspension deflection",
                                    None if susp is None else susp * 1e3, "limit susp_defl"),
        lambda: figures.with_limits(out.path("tire_force.png"), t,
                                    [(ln, nominal.signals["tire_force"][0]),
                                     (lo, optimal.signals["tire_force"][0])],
                                    "dynamic tyre force (N)", "Dynamic tyre force",
                                    None if tire is None else tire * static, "limit tire_load x static load",
                                    lift_off=static),  # unloading side: the road pushes with W - f
        lambda: figures.transmissibility(out.path("weighted_transmissibility.png"), model, designs),
        lambda: figures.acceleration_psd(out.path("seat_acceleration_psd.png"), model,
                                         [("nominal", nominal), ("optimal", optimal)]),
        lambda: figures.road_psd(out.path("road_psd.png"), scenario, nominal.road),
    ]
    for draw in shared(drawings, share):
        draw()


def write_optimize_files(out, res: OptimizationRun, doc: dict[str, Any], drawer=None) -> None:
    """Write a result into ``out``, an open :class:`optimizer.outputs.output.OutputDir` (the
    caller commits it): ``optimum.json``, ``timings.json``, ``nominal.csv`` and, for
    an optimum, ``design.toml``, ``optimal.csv`` and the comparison plots; then
    ``report.html`` and ``report.md``.

    The CSVs and plots come from the simulations the problem and the verification
    already ran: nothing is simulated again. With load cases they show the
    worst case (``res.problem``). ``drawer`` (:mod:`.figureworker`; None: here) draws
    the plots while the data files are written; the report, which embeds them,
    waits for them.
    """
    from ..formulation import designfile
    from . import runreport
    from .figureworker import Folder, Inline
    from .output import write_json, write_text

    drawer = drawer or Inline()
    shown = res.problem
    nominal = shown.nominal_simulation
    bound = res.actuator_force is not None  # the active bound: its force, not a car, is the answer
    if res.ok:  # first: the workers draw while the files below are written
        write_comparison_plots(out, nominal, res.simulation, shown, drawer)
        if bound:
            drawer.submit(write_control_plots, out if isinstance(drawer, Inline) else Folder(out.path("")),
                          res.simulation, res.control)
    write_json(out.path("optimum.json"), doc)
    write_json(out.path("timings.json"), timings(res))
    write_csv(timeseries_columns(nominal), out.path("nominal.csv"))
    if res.ok and not bound:  # a bound tunes nothing: its passive car is the scenario's
        write_text(out.path(designfile.NAME), designfile.text(
            shown.model.name, shown.params_for(res.values),
            f"qcar optimize: the optimal design, {shown.objective_spec} {res.objective_resim:.6g} "
            f"({doc['objective']['unit']}), on {shown.scenario.road} at {shown.scenario.speed_kmh:g} km/h",
            control=shown.control_for(res.values) if shown.control.semi_active else None))
    if res.ok:
        write_csv(timeseries_columns(res.simulation), out.path("optimal.csv"))
        if bound:
            # the force over the whole grid, lead-in included: what drives the exact re-simulation
            write_csv({"t": shown.scenario.grid(), "actuator_force": res.actuator_force},
                      out.path("actuator_force.csv"))
    figures_ = FIGURES + (CONTROL_FIGURES if bound else ())
    drawer.wait()
    runreport.write(out, f"qcar optimize: {shown.model.title}, minimise {shown.objective_spec}",
                    runreport.optimize_blocks(doc, out, figures_))


#: The plots of a controlled car's actuator, with the report's captions.
CONTROL_FIGURES = (("actuator_force.png", "actuator force over time with its limit"),
                   ("force_velocity.png", "actuator force against the relative velocity"))


def write_control_plots(out, sim, control: dict[str, Any]) -> None:
    """The actuator force over time with its ±force_max lines, and against the relative velocity."""
    from . import figures

    d = sim.signals["actuator_force"][0]
    v = sim.signals["body_vel"][0] - sim.signals["wheel_vel"][0]
    fmax = control["parameters"].get("force_max")
    label = f"{control['law']} (force r.m.s. {control['force_rms']:.4g} N)"
    figures.with_limits(out.path("actuator_force.png"), sim.t, [(label, d)], "actuator force d (N)",
                        "Actuator force (-d on the body, +d on the wheel)", fmax, "force_max")
    title = f"Force against velocity, mean power {control['power_mean']:.4g} W"
    figures.force_velocity(out.path("force_velocity.png"), v, d, title, fmax, "force_max")


def add_cases(doc: dict[str, Any], res) -> dict[str, Any]:
    """Add the load cases to an ``optimum.json`` document: ``aggregate``,
    ``worst_case`` and ``scenarios`` (every case's nominal and optimal values).

    The top-level ``objective`` becomes the aggregate; ``constraints`` and
    ``measures`` stay the worst case's.
    """
    agg = res.aggregate
    ok = doc["status"] == "optimal"
    doc["objective"].update(aggregate=agg["how"], nominal=agg["nominal"],
                            optimal=agg["optimal"] if ok else None,
                            improvement_pct=(100.0 * (1.0 - agg["optimal"] / agg["nominal"])
                                             if ok and agg["nominal"] else None))
    if not ok and "last_iterate" in doc:
        doc["last_iterate"]["objective"] = agg["optimal"]
    cases = [dict(c) for c in res.cases]
    if not ok:  # nothing may look like an optimum
        for c in cases:
            c["objective"] = dict(c["objective"], optimal=None, improvement_pct=None)
            c["constraints"] = [dict(k, optimal=None) for k in c["constraints"]]
            c["measures"] = {"nominal": c["measures"]["nominal"]}
    doc["aggregate"] = agg["how"]
    doc["worst_case"] = res.worst_case
    doc["scenarios"] = cases
    return doc
