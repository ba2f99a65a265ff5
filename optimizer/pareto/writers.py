"""The files of a front: ``pareto.csv``, ``pareto.json``, ``pareto.png``, and its terminal lines.

Pure functions of a computed :class:`optimizer.pareto.front.Front`: nothing here
solves or simulates.
"""
from __future__ import annotations

import csv
import io
import math
import sys
from typing import Any

from qcar.models import validity
from qcar.models.metrics import METRIC_COLUMNS
from qcar.models.parameters import NONLINEAR_UNITS
from qcar.models.parameters import UNITS as _LINEAR_UNITS
from qcar.models.vehicle import ALL_TUNABLE

from ..formulation.objectives import CONSTRAINTS, OBJECTIVES
from ..optimization.driver import TOLERANCE
from ..outputs import plots
from ..outputs.output import OutputDir, write_json, write_text
from ..outputs.writers import fmt, simulator_text
from ..solvers.methods import ipopt_options
from .front import DOMINANCE_RTOL, Front, front_status

#: Metric columns that lead the CSV (as issue 5 names them), then the rest.
LEAD_METRICS = ("seat_wrms", "suspension_defl_max", "seat_suspension_defl_max", "tire_load_ratio_max")
#: Parameter columns of the CSV: every tunable parameter of any model (empty
#: where the front's model has no such parameter), so that fronts of every model
#: share one layout.
PARAM_COLUMNS = ALL_TUNABLE


def metric_columns() -> tuple[str, ...]:
    """Every re-simulated metric column (flattened metric names), in CSV order."""
    rest = tuple(c for c in METRIC_COLUMNS if c not in LEAD_METRICS)
    return LEAD_METRICS + rest + ("tire_load_rms_ratio",)


#: Units of every parameter, the nonlinear elements' included.
UNITS = {**_LINEAR_UNITS, **NONLINEAR_UNITS}


def element_columns(problem) -> tuple[str, ...]:
    """The nonlinear elements' design variables of ``problem`` (columns after :data:`PARAM_COLUMNS`;
    none for a linear car)."""
    return tuple(n for n in problem.design if n not in PARAM_COLUMNS)


def csv_columns(margins: list[str] | tuple[str, ...] = (), elements: tuple[str, ...] = ()) -> list[str]:
    """The header of ``pareto.csv``, with the ``margins`` columns (see
    :func:`margin_columns`) after the metrics and the nonlinear ``elements`` tuned
    (:func:`element_columns`) after the parameters."""
    return ["point", "tradeoff_limit", "objective", *metric_columns(), *margins, *PARAM_COLUMNS,
            *elements, "status", "dominated"]


def margin_columns(front: Front) -> list[str]:
    """``<limit>_margin`` columns of ``pareto.csv``: each limit's re-simulated
    margin ``1 - value / limit`` (the trade-off's against the point's own limit)."""
    return [f"{c}_margin" for c in (*front.limits, front.tradeoff)]


def _unit(problem) -> str:
    return OBJECTIVES[problem.objective[0][0]].unit if len(problem.objective) == 1 else "-"


def rows(front: Front) -> list[dict[str, Any]]:
    """One dict per point with the CSV's columns."""
    out = []
    for p in front.points:
        row: dict[str, Any] = {"point": p.index, "tradeoff_limit": p.limit, "objective": p.objective}
        row.update({c: p.metrics.get(c) for c in metric_columns()})
        row.update({n: p.values.get(n, front.problem.base.get(n))
                    for n in PARAM_COLUMNS + element_columns(front.problem)})
        row["status"] = p.status
        row["dominated"] = p.dominated
        row.update({f"{c}_margin": p.margins.get(c) for c in (*front.limits, front.tradeoff)})
        out.append(row)
    return out


def csv_text(front: Front) -> str:
    """``pareto.csv`` (fixed float format: the same front gives the same bytes)."""
    cols = csv_columns(margin_columns(front), element_columns(front.problem))
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for r in rows(front):
        w.writerow([fmt(r.get(c)) for c in cols])
    return buf.getvalue()


def document(front: Front, versions: dict[str, str] | None = None) -> dict[str, Any]:
    """The ``pareto.json`` document (no wall times: the same inputs give the same file)."""
    prob = front.problem
    t = CONSTRAINTS[front.tradeoff]
    nominal_params = {n: prob.base[n] for n in PARAM_COLUMNS + element_columns(prob) if n in prob.base}
    statuses = [p.status for p in front.points]
    doc: dict[str, Any] = {
        "status": front_status(front),
        "objective": {"name": prob.objective_spec, "unit": _unit(prob),
                      "metric": OBJECTIVES[prob.objective[0][0]].metric if len(prob.objective) == 1
                      else None,
                      "nominal": front.nominal_objective},
        "tradeoff": {"name": front.tradeoff, "unit": t.unit, "metric": t.metric,
                     "description": t.help, "range": list(front.range),
                     "range_source": front.range_source, **{k: v for k, v in front.range_info.items()
                                                            if k not in ("source",)}},
        "points": len(front.points),
        "counts": {s: statuses.count(s) for s in ("optimal", "infeasible", "failed")}
        | {"non_dominated": len(front.front)},
        "front": [{"point": p.index, "tradeoff_limit": p.limit, "objective": p.objective,
                   "tradeoff_value": p.resim.get(front.tradeoff),
                   "parameters": {n: p.values.get(n, prob.base.get(n)) for n in nominal_params},
                   "status": p.status, "message": p.message, "dominated": p.dominated,
                   "margins": dict(p.margins), "backoff_rounds": p.backoff_rounds}
                  for p in front.points],
        "nominal": {"parameters": nominal_params, "objective": front.nominal_objective,
                    "tradeoff_value": front.nominal_tradeoff,
                    "metrics": dict(front.nominal_metrics)},
        "limits": [{"name": c, "unit": CONSTRAINTS[c].unit, "limit": v,
                    "limit_source": prob.limit_source.get(c), "nominal": prob.nominal[c]}
                   for c, v in front.limits.items()],
        "design": list(prob.design),
        "bounds": {k: list(v) for k, v in prob.bounds.items()},
        "scenario": prob.scenario.to_dict(),
        "model": prob.model.name,
        "vehicle": dict(prob.base),
        "statistic": prob.statistic_record(),
        "solver": solver_record(front),
        "verification": {"simulator": simulator_text(prob.scenario.dt), "tolerance": TOLERANCE,
                         "dominance_rtol": DOMINANCE_RTOL},
        "files": ["pareto.csv", "pareto.json", "pareto.png", "report.html", "report.md"],
        "warnings": validity.records(findings(front)),
    }
    if prob.statistic == "stationary":
        doc["verification"]["simulator"] = ("numpy Lyapunov equation of models/stationary.py; one exact "
                                            "simulation over a full road period per point")
        doc["verification"]["simulation"] = front.simulation_check
    if versions:
        doc["versions"] = versions
    return doc


def solver_record(front: Front) -> dict[str, Any]:
    """``pareto.json``'s ``solver`` section: how the points were solved (no wall times)."""
    prob = front.problem
    points = [{"point": p.index, "limit": p.limit, "start": p.start, "iterations": p.iterations,
               "status": p.solver_status, "backoff_rounds": p.backoff_rounds} for p in front.points]
    if front.method == "nsga2":
        return {"method": "nsga2", "design_variables": front.nlp_variables,
                "constraints": front.nlp_constraints,
                "sweep": "pymoo's NSGA-II on the objective and the trade-off measure, the other limits "
                         "as constraints at their exact values; each point is the best evaluated "
                         "design within its limits",
                **front.sweep, "points": points}
    if front.method == "shooting":
        return {
            "method": "shooting",
            "design_variables": front.nlp_variables,
            "constraints_per_solve": front.nlp_constraints,
            "iterations_total": int(sum(p.iterations for p in front.points)),
            "sweep": "every point by SLSQP on the exact simulator (every sample of the peaks "
                     "constrained) from the best screened design under its limits, then from a "
                     "neighbour's design where that lies elsewhere; the solves of a round share one "
                     "batched simulation",
            **front.sweep,
            "points": points,
            "global": front.global_search,
        }
    return {
        "method": "collocation" if prob.statistic == "record" else "lyapunov",
        "nlp_variables": front.nlp_variables,
        "nlp_constraints": front.nlp_constraints, "grid": front.grid,
        "nlp_builds": 1,
        "iterations_total": int(sum(p.iterations for p in front.points if p.start != "relaxed")
                                + sum(front.range_info.get(k, {}).get("iterations", 0)
                                      for k in ("relaxed_solve", "epigraph_solve"))),
        "sweep": "two chains, from the tight end and from the loose end to the middle; each "
                 "point warm-starts (primal and dual) from the last converged neighbour in "
                 "its chain",
        "points": points,
        "nlp_limits": dict(front.nlp_limits),
        "global": front.global_search,
        "ipopt_options": ipopt_options("lyapunov" if prob.statistic == "stationary" else "collocation"),
    }


def findings(front: Front) -> list:
    """Validity findings of a front: sampling, and tyre lift-off of the nominal design and every point.

    No verified point lifts off (:func:`driver.classify` fails such points); a
    point's finding says why it failed."""
    prob = front.problem
    out = validity.sampling(prob.scenario) + validity.from_measures(prob.nominal, None, "nominal design: ")
    for p in front.points:
        out += validity.from_measures(p.resim or {}, None, f"point {p.index}: ")
    return out


_AXIS = {
    "susp_defl": "peak suspension deflection |x2 − x3|",
    "seat_defl": "peak seat deflection |x1 − x2|",
    "tire_load": "peak dynamic tyre load / static wheel load",
    "lift_off": "peak unloading tyre force / static wheel load",
    "susp_defl_rms": "r.m.s. suspension deflection x2 − x3",
    "seat_defl_rms": "r.m.s. seat deflection x1 − x2",
    "tire_load_rms": "r.m.s. dynamic tyre load / static wheel load",
}
_OBJ_AXIS = {"wrms": "Wk-weighted r.m.s. seat acceleration", "vdv": "seat VDV",
             "rms": "r.m.s. seat acceleration", "tire-load": "r.m.s. dynamic tyre force"}


def _axis_scale(unit: str) -> tuple[float, str]:
    """Plot lengths in mm (the scale and the unit shown); other units as they are."""
    return (1e3, "mm") if unit == "m" else (1.0, unit)


def plot(front: Front, path) -> None:
    """The front, dominated and failed points, the nominal design, a few labelled designs and
    the limits held; lengths in mm, quantities by name."""
    prob = front.problem
    t = CONSTRAINTS[front.tradeoff]
    unit = _unit(prob)
    sx, ux = _axis_scale(t.unit)
    fig, ax = plots.subplots(figsize=(8, 5))
    fr = front.front
    x = [p.resim[front.tradeoff] * sx for p in fr]
    y = [p.objective for p in fr]
    ax.plot(x, y, "o-", color="C0", lw=1.2, ms=5, label="non-dominated (re-simulated)")
    dom = [p for p in front.points if p.ok and p.dominated]
    if dom:
        ax.plot([p.resim[front.tradeoff] * sx for p in dom], [p.objective for p in dom], "o",
                mfc="none", color="C1", label="dominated")
    bad = [p for p in front.points if not p.ok and p.resim and math.isfinite(p.objective)]
    if bad:
        ax.plot([p.resim[front.tradeoff] * sx for p in bad], [p.objective for p in bad], "x",
                color="C3", label="infeasible / failed")
    xn = front.nominal_tradeoff * sx
    ax.plot([xn], [front.nominal_objective], "*", ms=13, color="k", label="nominal design")
    # the nominal's label goes below-left, the points' labels above-right: they never overlap
    ax.annotate("nominal", (xn, front.nominal_objective), textcoords="offset points",
                xytext=(-8, -14), ha="right", fontsize=8)
    lines = []
    if fr:
        for k in sorted({0, len(fr) // 2, len(fr) - 1}):
            p = fr[k]
            ax.annotate(f"#{p.index}", (x[k], y[k]), textcoords="offset points", xytext=(6, 6),
                        fontsize=8, color="C0")
            lines.append(f"#{p.index}: " + ", ".join(
                f"{n} {p.values[n]:8.1f} {UNITS[n]}" for n in prob.design))
    held = [f"{_AXIS.get(c, c)} <= {v * _axis_scale(CONSTRAINTS[c].unit)[0]:.4g} "
            f"{_axis_scale(CONSTRAINTS[c].unit)[1]}" for c, v in front.limits.items()]
    if held:
        lines += ["", "held: " + held[0]] + ["      " + h for h in held[1:]]
    if lines:
        ax.text(0.98, 0.62, "\n".join(lines), transform=ax.transAxes, ha="right", va="top",
                fontsize=7, family="monospace",
                bbox={"boxstyle": "round", "fc": "white", "ec": "0.7", "alpha": 0.9})
    ax.set_xlabel(f"{_AXIS[front.tradeoff]} ({ux})")
    o = prob.objective[0][0] if len(prob.objective) == 1 else None
    yname = _OBJ_AXIS.get(o, prob.objective_spec)
    ax.set_ylabel(f"{yname} ({unit})")
    ax.set_title(f"Trade-off: {yname} against {_AXIS[front.tradeoff]}\n"
                 f"({len(fr)} of {len(front.points)} points on the front)", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    plots.save(fig, path)


def write(front: Front, out, versions: dict[str, str] | None = None,
          extra: dict[str, dict] | None = None):
    """Write ``pareto.csv``, ``pareto.json``, ``pareto.png``, the run report (and the
    JSON documents ``extra``, name -> document) into ``out`` and commit it; ``out``
    is an open :class:`optimizer.outputs.output.OutputDir` (checked and locked before the
    solves) or a folder path."""
    from ..outputs import runreport

    if not isinstance(out, OutputDir):
        with OutputDir(out) as od:
            return write(front, od, versions, extra)
    write_text(out.path("pareto.csv"), csv_text(front))
    doc = document(front, versions)
    write_json(out.path("pareto.json"), doc)
    plot(front, out.path("pareto.png"))
    runreport.write(out, f"qcar pareto: {doc['objective']['name']} against {front.tradeoff}",
                    runreport.pareto_blocks(doc, out, [("pareto.png", "trade-off front")]))
    for name, edoc in (extra or {}).items():
        write_json(out.path(name), edoc)
    return out.commit()


def progress_bar(total: int, desc: str, quiet: bool):
    """A tqdm bar on stderr, as the study runner's; returns (bar, tick).

    Shown only when stderr is a terminal and not ``quiet`` (:func:`optimizer.execution.progress.on_terminal`).
    """
    from tqdm import tqdm

    from ..execution.progress import on_terminal

    bar = tqdm(total=total, desc=desc, unit="solve", file=sys.stderr, disable=not on_terminal(quiet),
               dynamic_ncols=True, smoothing=0.1)

    def tick(label: str) -> None:
        bar.set_postfix_str(label, refresh=False)
        bar.update(1)

    return bar, tick


def summary_lines(front: Front) -> list[str]:
    """A small table of the points for the terminal."""
    prob = front.problem
    lines = [f"  {'point':>5s} {'limit':>11s} {front.tradeoff:>13s} {prob.objective_spec:>12s} "
             f"{'status':>10s}  front"]
    for p in front.points:
        tag = "" if p.dominated is None else ("dominated" if p.dominated else "yes")
        lines.append(f"  {p.index:>5d} {p.limit:>11.5g} {p.resim.get(front.tradeoff, math.nan):>13.5g} "
                     f"{p.objective:>12.5g} {p.status:>10s}  {tag}")
    lines.append(f"  {'nominal':>5s} {'':>11s} {front.nominal_tradeoff:>13.5g} "
                 f"{front.nominal_objective:>12.5g}")
    return lines


def time_line(front: Front) -> str:
    """The terminal's ``time:`` line: the stages of the front's method (wall times, s)."""
    tm = front.timing
    if front.method == "nsga2":
        return (f"time: NSGA-II {tm['sweep_s']:.2f} s, re-simulation {tm['resim_s']:.2f} s, total "
                f"{tm['total_s']:.2f} s")
    if front.method == "shooting":
        return (f"time: range {tm['range_s']:.2f} s, points {tm['sweep_s']:.2f} s, re-simulation "
                f"{tm['resim_s']:.2f} s, total {tm['total_s']:.2f} s")
    return (f"time: build {tm['build_s']:.2f} s, range {tm['range_s']:.2f} s, sweep {tm['sweep_s']:.2f} s, "
            f"re-simulation {tm['resim_s']:.2f} s (back-off {tm.get('backoff_s', 0):.2f} s, seeding "
            f"{tm.get('seed_s', 0):.2f} s), total {tm['total_s']:.2f} s")
