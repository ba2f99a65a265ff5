"""Writers: the files of a result as pure functions of that result.

Nothing here simulates or solves; each function turns values already
computed into text (or a table), so that the same result always gives the
same bytes.
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
from qcar.models.parameters import UNITS

from .backoff import margins
from .objectives import CONSTRAINTS, OBJECTIVES

if TYPE_CHECKING:
    from .driver import OptimizationResult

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
    """The ``timeseries.csv`` columns (SI, :data:`TIMESERIES_COLUMNS` order) of design ``index``."""
    cols = {"t": sim.t, "road": sim.road}
    for c in TIMESERIES_COLUMNS[2:]:
        cols[c] = sim.signals[c][index]
    return cols


def write_csv(columns, path) -> None:
    """CSV of ``columns`` with 10 significant digits, written atomically."""
    from .output import csv_text, write_text

    write_text(path, csv_text(columns))


def record(model, params, scenario) -> dict:
    """The provenance block every result file carries."""
    from .output import versions

    return {"model": model.name, "scenario": scenario.to_dict(),
            "parameters": {k: float(v) for k, v in params.items()}, "versions": versions()}


def simulator_text(dt: float) -> str:
    """How results are re-simulated, as result files record it."""
    return (f"exact LTI (modal recurrence with first-order hold; matrix exponential for "
            f"near-defective designs), dt = {dt:g} s")


def optimum_document(res: OptimizationResult, versions: dict[str, str] | None = None) -> dict[str, Any]:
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
    solver = {"method": res.method, "iterations": res.iterations, "wall_s": res.wall_s,
              "nlp_variables": res.nlp_variables, "status": res.solver_status,
              "build_s": res.build_s}
    for key in ("grid", "nlp_constraints", "solve_s", "simulations", "backoff_rounds", "backoff",
                "nlp_limits", "result_from", "global"):
        if key in res.extra:
            solver[key] = res.extra[key]
    if res.method == "collocation":
        from .methods import ipopt_options  # deferred: only collocation results need CasADi

        solver["ipopt_options"] = ipopt_options()
    doc = {
        "status": res.status,
        "message": res.message,
        "objective": {"name": prob.objective_spec, "unit": unit, "nominal": nominal_obj,
                      "optimal": res.objective_resim,
                      "improvement_pct": 100.0 * (1.0 - res.objective_resim / nominal_obj)
                      if nominal_obj else None},
        "parameters": {n: res.values.get(n, prob.base[n]) for n in prob.model.tunable},
        "nominal_parameters": {n: prob.base[n] for n in prob.model.tunable},
        "constraints": cons,
        "verification": {"objective_resimulated": res.objective_resim,
                         "objective_solver": res.objective_solver, "rel_error": rel,
                         "constraints_ok": all(c["ok"] for c in cons), "tolerance": res.tolerance,
                         "simulator": simulator_text(prob.scenario.dt)},
        "solver": solver,
        "design": list(prob.design),
        "bounds": {k: list(v) for k, v in prob.bounds.items()},
        "scenario": prob.scenario.to_dict(),
        "model": prob.model.name,
        "vehicle": dict(prob.base),
        "measures": {"nominal": dict(prob.nominal), "optimal": dict(res.resim)},
    }
    if not res.ok:
        # nothing may look like an optimum: the solver's last point is kept apart
        doc["last_iterate"] = {"objective": doc["objective"]["optimal"], "parameters": doc["parameters"],
                               "constraints": {c["name"]: c["optimal"] for c in cons}}
        doc["objective"]["optimal"] = None
        doc["objective"]["improvement_pct"] = None
        doc["parameters"] = None
        for c in cons:
            c["optimal"] = None
    if versions:
        doc["versions"] = versions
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

    def row(name, a, b, unit=""):
        ch = f"{100 * (b / a - 1):+.1f}%" if a else ""
        lines.append(f"  {name:<22s} {a:>12.5g} {b:>12.5g} {ch:>9s} {unit}")

    o = doc["objective"]
    row(f"objective {o['name']}", o["nominal"], o["optimal"] if ok else last["objective"], o["unit"])
    params = doc["parameters"] if ok else last["parameters"]
    for n, v in params.items():
        row(n, doc["nominal_parameters"][n], v, UNITS[n])
    for c in doc["constraints"]:
        tag = "active" if (ok and c["active"]) else ("VIOLATED" if not c["ok"] else "")
        val = c["optimal"] if ok else last["constraints"][c["name"]]
        row(f"{c['name']} (<= {c['limit']:.4g})", c["nominal"], val, f"{c['unit']} {tag}")
    return "\n".join(lines)


def write_comparison_plots(out, nominal, optimal, problem) -> None:
    """Seat acceleration, weighted transmissibility, suspension deflection, tyre force."""
    from qcar.models import weighting

    from . import plots

    t = nominal.t
    plots.stacked(out.path("seat_acceleration.png"), t, [
        ("seat acceleration (m/s²)", [("nominal", nominal.signals["seat_acc"][0]),
                                      ("optimal", optimal.signals["seat_acc"][0])]),
        ("Wk-weighted (m/s²)", [("nominal", nominal.signals["seat_wacc"][0]),
                                ("optimal", optimal.signals["seat_wacc"][0])]),
    ], "Seat acceleration: nominal vs optimal")
    plots.time_series(out.path("suspension_deflection.png"), t,
                      [("nominal", nominal.signals["susp_defl"][0] * 1e3),
                       ("optimal", optimal.signals["susp_defl"][0] * 1e3)],
                      "suspension deflection x2 - x3 (mm)", "Suspension deflection")
    plots.time_series(out.path("tire_force.png"), t,
                      [("nominal", nominal.signals["tire_force"][0]),
                       ("optimal", optimal.signals["tire_force"][0])],
                      "dynamic tyre force (N)", "Dynamic tyre force")
    f = np.logspace(-1, 2, 400)
    fig, ax = plots.subplots(figsize=(7, 3.6))
    for label, sim in (("nominal", nominal), ("optimal", optimal)):
        ss = problem.model.matrices(sim.params, ("seat_acc",))
        a, b, c = ss.A[0], ss.B0[0], ss.C[0, 0]
        h = np.array([c @ np.linalg.solve(2j * np.pi * fi * np.eye(a.shape[0]) - a, b) for fi in f])
        ax.loglog(f, np.abs(h) * weighting.magnitude(f), label=label)
    ax.set_xlabel("frequency f (Hz)")
    ax.set_ylabel("|Wk · a_seat / x_road| (1/s²)")
    ax.set_title("Wk-weighted seat acceleration transmissibility")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    plots.save(fig, out.path("weighted_transmissibility.png"))


def write_optimize_files(out_dir, res: OptimizationResult, doc: dict[str, Any]):
    """``optimum.json``, ``nominal.csv`` and, for an optimum, ``optimal.csv`` and the
    comparison plots, into ``out_dir`` (appearing only when complete); returns the folder.

    The CSVs and plots come from the simulations the problem and the verification
    already ran: nothing is simulated again.
    """
    from .output import OutputDir, write_json

    prob = res.problem
    nominal = prob.nominal_simulation
    with OutputDir(out_dir) as out:
        write_json(out.path("optimum.json"), doc)
        write_csv(timeseries_columns(nominal), out.path("nominal.csv"))
        if res.ok:
            write_csv(timeseries_columns(res.simulation), out.path("optimal.csv"))
            write_comparison_plots(out, nominal, res.simulation, prob)
        return out.commit()
