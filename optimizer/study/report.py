"""Study outputs beyond cases.csv: plots, variation tables, the paper comparison."""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from qcar.models.metrics import METRIC_UNITS
from qcar.models.parameters import DESCRIPTIONS, NONLINEAR_DESCRIPTIONS, NONLINEAR_UNITS
from qcar.models.parameters import UNITS as _LINEAR_UNITS

from ..formulation.objectives import OBJECTIVES
from . import paper
from .cases import fmt
from .config import SCENARIO_UNITS, Study

#: Units of every parameter, the nonlinear elements' included.
UNITS = {**_LINEAR_UNITS, **NONLINEAR_UNITS}

#: Metrics shown in the plots (one panel each).
PLOT_METRICS = ("seat_wrms", "seat_acc_max", "seat_acc_rms", "seat_disp_max",
                "suspension_defl_max", "tire_load_ratio_max")
#: The paper's table columns: seat acceleration max and r.m.s., displacement max and r.m.s.
TABLE_METRICS = paper.COLUMNS
SCENARIO_LABELS = {"road": "road", "speed_kmh": "speed", "duration_s": "duration",
                   "seed": "road seed", "dt": "time step", "lead_in_s": "lead-in"}


def field_label(name: str) -> str:
    """Axis label of a varied field, with its unit."""
    if name in UNITS:
        return f"{DESCRIPTIONS.get(name) or NONLINEAR_DESCRIPTIONS[name]} {name} ({UNITS[name]})"
    unit = SCENARIO_UNITS.get(name, "")
    return f"{SCENARIO_LABELS.get(name, name)} ({unit})" if unit else SCENARIO_LABELS.get(name, name)


#: Quantity names of the plotted metric columns (axis labels say what, then the unit).
METRIC_NAMES = {
    "seat_wrms": "seat a_w (Wk r.m.s.)", "seat_acc_max": "peak seat acceleration",
    "seat_acc_rms": "r.m.s. seat acceleration", "seat_disp_max": "peak seat displacement",
    "seat_disp_rms": "r.m.s. seat displacement", "suspension_defl_max": "peak suspension deflection",
    "tire_load_ratio_max": "peak tyre load / static load", "objective_optimal": "optimal objective",
    "seat_vdv": "seat VDV", "body_wrms": "body a_w (Wk r.m.s.)",
}


def metric_label(name: str, study: Study | None = None) -> str:
    """Axis label of a metric column: the quantity's name and its unit (the optimal objective's
    from the study's objective)."""
    unit = METRIC_UNITS.get(name, "")
    what = METRIC_NAMES.get(name, name)
    if name == "objective_optimal" and study is not None and study.optimize:
        what = f"optimal objective {study.optimize.get('objective')}"
        unit = _unit(study, name)
    if name.startswith("opt_"):
        unit = UNITS.get(name[4:], "")
        what = f"optimal {DESCRIPTIONS.get(name[4:], name[4:])} {name[4:]}"
    return f"{what} ({unit})" if unit and unit != "label" else what


def _num(s: str) -> float:
    try:
        return float(s)
    except (TypeError, ValueError):
        return math.nan


def _field_rows(study: Study, rows: list[dict[str, str]], name: str) -> list[dict[str, str]]:
    if study.kind == "variation":
        return [r for r in rows if r["varied"] in ("nominal", name)]
    return rows


def plot_metrics(study: Study) -> tuple[str, ...]:
    """The metrics plotted against each field."""
    if study.kind == "optimize":
        return ("objective_optimal", *(f"opt_{d}" for d in study.optimize["design"]),
                "suspension_defl_max", "tire_load_ratio_max")
    return PLOT_METRICS


def _nominal_and_paper(ax, study: Study, field: str, metric: str) -> None:
    """A dotted line at the field's nominal value; with ``reference = "paper"``, the paper's
    published values of this metric (Tables 1-3) as red crosses."""
    from qcar.models.scenario import Scenario
    from qcar.models.vehicle import get_model

    nominal = get_model(study.model).nominal.get(field)
    if nominal is None and field in ("speed_kmh", "duration_s"):
        nominal = getattr(Scenario(), field)
    if nominal is not None:
        ax.axvline(float(nominal), color="0.4", ls=":", lw=1.0, label="nominal")
    ref = paper.TABLES.get(field) if study.reference == "paper" else None
    if ref and metric in paper.COLUMNS:
        k = paper.COLUMNS.index(metric)
        ax.plot(ref["values"], [ref["rows"][r][k] for r in ("Min", "Nominal", "Max")], "x", color="C3",
                ms=6, label=f"paper, Table {ref['table']}")
    if nominal is not None or ref:
        ax.legend(fontsize=6, loc="best")


def _short(specs: list[str]) -> list[str]:
    """Tick labels of control specs: the law's name, numbered where a law appears more than once
    (cases.csv holds the full specs)."""
    laws = [s.split(":")[0] for s in specs]
    seen: dict[str, int] = {}
    out = []
    for law in laws:
        seen[law] = seen.get(law, 0) + 1
        out.append(law if laws.count(law) == 1 else f"{law} #{seen[law]}")
    return out


def write_plots(study: Study, rows: list[dict[str, str]], out: Path) -> list[str]:
    """One PNG per varied field, a panel per key metric; returns the file names."""
    from ..outputs import plots
    from ..outputs.output import write_atomic

    names = []
    metrics = plot_metrics(study)
    for name in study.fields:
        sel = [r for r in _field_rows(study, rows, name) if not r.get("error")]
        if not sel:
            continue
        categorical = name in ("road", "control")  # text values, one tick each
        xs_raw = [r[name] for r in sel]
        if categorical:
            cats = list(dict.fromkeys(xs_raw))
            xs = [cats.index(x) for x in xs_raw]
        else:
            xs = [_num(x) for x in xs_raw]
        ncol = 3 if len(metrics) > 4 else 2
        nrow = math.ceil(len(metrics) / ncol)
        fig, axes = plots.subplots(nrow, ncol, figsize=(4.0 * ncol, 2.9 * nrow), squeeze=False)
        dense = (len(sel) > 60 or study.kind == "sample"
                 or (study.kind != "variation" and len(study.fields) > 1))
        for ax, m in zip(axes.flat, metrics):
            ys = [_num(r.get(m)) for r in sel]
            pairs = sorted((x, y) for x, y in zip(xs, ys) if math.isfinite(x))
            if dense:
                ax.plot([p[0] for p in pairs], [p[1] for p in pairs], ".", ms=2 if len(pairs) > 500 else 5,
                        alpha=0.5 if len(pairs) > 500 else 0.9, rasterized=True)
            else:
                ax.plot([p[0] for p in pairs], [p[1] for p in pairs], "o-", ms=4, lw=1)
            _nominal_and_paper(ax, study, name, m)
            ax.set_xlabel(field_label(name), fontsize=8)
            ax.set_ylabel(metric_label(m, study), fontsize=8)
            ax.tick_params(labelsize=7)
            ax.grid(True, alpha=0.3)
            if categorical:
                ax.set_xticks(range(len(cats)))
                ax.set_xticklabels(_short(cats) if name == "control" else cats, fontsize=7,
                                   rotation=30 if name == "control" else 0)
                ax.set_xlim(-0.5, len(cats) - 0.5)  # the outer tick labels stay inside the figure
            for x, r in zip(xs, sel):  # a case without a value says why, where its point would be
                why = _why_left_out(study, r)
                if why is not None and math.isfinite(x):
                    ax.text(x, 0.5, why, transform=ax.get_xaxis_transform(), rotation=90, fontsize=7,
                            color="C3", ha="center", va="center")
        for ax in list(axes.flat)[len(metrics):]:
            ax.set_visible(False)
        fig.suptitle(f"{study.name}: metrics against {name}\n{_statistic_note(study)}", fontsize=9)
        fig.subplots_adjust(left=0.08, right=0.98, bottom=0.1, top=0.87, wspace=0.35, hspace=0.45)
        fname = f"plot_{name}.png"
        write_atomic(out / fname, lambda p, fig=fig: _save(fig, p))
        names.append(fname)
    return names


def _statistic_note(study: Study) -> str:
    """Which statistic the plotted values are (one line, in the figure's title)."""
    sc = study.scenario
    seed = "its own seed" if "seed" in study.fields else f"seed {sc.get('seed')}"
    duration = "its own duration" if "duration_s" in study.fields else f"{float(sc.get('duration_s')):g} s"
    record = f"one record per case ({seed}, {duration})"
    if study.kind == "optimize" and (study.optimize or {}).get("statistic") == "stationary":
        sigma = float(study.optimize["sigma"])  # a stationary study records its K (the spec's default)
        return (f"optimal objective: stationary (Lyapunov, peaks as {sigma:g} sigma); "
                f"the other metrics: {record} of the optimum")
    return f"values over {record}"


def _save(fig, path: Path) -> None:
    from ..outputs import plots

    # fixed margins instead of tight_layout (which costs ~0.5 s per many-panel figure)
    plots.save(fig, path, tight=False, dpi=100)


def variation_tables(study: Study, rows: list[dict[str, str]]) -> dict[str, list[dict[str, Any]]]:
    """Per varied field: rows Min / Nominal / Max (and any values between), paper layout.

    With ``reference = "paper"`` and a field of the paper's Tables 1-3, each row
    also carries the published value and the relative difference ours/paper - 1.
    """
    nominal = next((r for r in rows if r["varied"] == "nominal"), None)
    tables = {}
    for v in study.vary:
        name = v["name"]
        sel = [r for r in rows if r["varied"] == name]
        if nominal is not None:
            sel.append(nominal)
        sel.sort(key=lambda r, f=name: r[f] if f in ("road", "control") else _num(r[f]))
        ref = paper.TABLES.get(name) if study.reference == "paper" else None
        use_ref = ref is not None and len(sel) == 3
        out = []
        for i, r in enumerate(sel):
            is_nom = r is nominal
            label = ("Nominal" if is_nom else "Min" if i == 0 else "Max" if i == len(sel) - 1
                     else "")
            row: dict[str, Any] = {"row": label, name: r[name]}
            for m in TABLE_METRICS:
                row[m] = r.get(m, "")
            if use_ref and label in ref["rows"]:
                for m, pv in zip(TABLE_METRICS, ref["rows"][label]):
                    ours = _num(r.get(m))
                    row[f"paper_{m}"] = fmt(pv)
                    row[f"rel_diff_{m}"] = fmt(ours / pv - 1.0) if math.isfinite(ours) else ""
            out.append(row)
        tables[name] = out
    return tables


def write_tables(tables: dict[str, list[dict[str, Any]]], out: Path) -> list[str]:
    """``table_<field>.csv`` per varied field (atomic)."""
    from ..outputs.output import write_text
    from .cases import CaseFile

    names = []
    for name, rows in tables.items():
        cols = list(dict.fromkeys(k for r in rows for k in r))
        text = CaseFile.text([cols] + [[str(r.get(c, "")) for c in cols] for r in rows])
        fname = f"table_{name}.csv"
        write_text(out / fname, text)
        names.append(fname)
    return names


def format_tables(study: Study, tables: dict[str, list[dict[str, Any]]]) -> str:
    """The variation tables as text, with the paper's values when referenced."""
    lines = []
    for name, rows in tables.items():
        ref = paper.TABLES.get(name) if study.reference == "paper" else None
        title = f"Variation of {field_label(name)}: passenger seat"
        if ref and any("paper_seat_acc_max" in r for r in rows):
            title += f" (paper Table {ref['table']}: {ref['title']})"
        lines.append(title)
        lines.append(f"  {'':8s} {name:>10s} | {'acc max':>9s} {'acc rms':>9s} | "
                     f"{'disp max':>9s} {'disp rms':>9s}   (m/s^2, m)")
        for r in rows:
            vals = " ".join(f"{_num(r[m]):9.4g}" for m in TABLE_METRICS[:2])
            vals2 = " ".join(f"{_num(r[m]):9.4g}" for m in TABLE_METRICS[2:])
            lines.append(f"  {r['row']:8s} {r[name]:>10s} | {vals} | {vals2}")
            if "paper_seat_acc_max" in r:
                pv = [r[f"paper_{m}"] for m in TABLE_METRICS]
                rd = [_num(r[f"rel_diff_{m}"]) for m in TABLE_METRICS]
                lines.append(f"  {'  paper':8s} {'':>10s} | {_num(pv[0]):9.4g} {_num(pv[1]):9.4g} | "
                             f"{_num(pv[2]):9.4g} {_num(pv[3]):9.4g}")
                lines.append(f"  {'  diff':8s} {'':>10s} | "
                             + " ".join(f"{x:+9.1%}" for x in rd[:2]) + " | "
                             + " ".join(f"{x:+9.1%}" for x in rd[2:]))
        lines.append("")
    return "\n".join(lines)


def notes(study: Study) -> list[str]:
    """Caveats recorded in study.json and printed."""
    out = []
    if study.reference == "paper":
        out += list(paper.NOTES)
    if study.kind == "sample" and "seed" in study.fields:
        out.append("Road seeds are sampled per case: statistics over the cases average over "
                   "road realisations.")
    return out


def _why_left_out(study: Study, row: dict[str, str]) -> str | None:
    """Why a case is left out of the summary (None when it is in it): an error, or an
    optimization that did not end optimal (its status)."""
    if row.get("error"):
        return f"error: {row['error']}"
    if study.kind == "optimize" and row.get("status") != "optimal":
        return row.get("status") or "no status"
    return None


def case_label(study: Study, row: dict[str, str]) -> str:
    """A case as a reader names it: ``case 4 (road iso8608:E)``."""
    fields = ", ".join(f"{f} {row.get(f, '')}" for f in study.fields)
    return f"case {row.get('case_id')}" + (f" ({fields})" if fields else "")


def left_out(study: Study, rows: list[dict[str, str]]) -> list[dict[str, Any]]:
    """The cases :func:`summary` leaves out, each ``{case_id, case, reason}`` (``case`` as
    :func:`case_label` names it; ``reason`` ``infeasible``, ``failed`` or ``error: ...``)."""
    out = []
    for r in rows:
        why = _why_left_out(study, r)
        if why is not None:
            out.append({"case_id": int(r["case_id"]), "case": case_label(study, r), "reason": why})
    return out


def _unit(study: Study, metric: str) -> str:
    if metric == "objective_optimal":
        obj = OBJECTIVES.get(str((study.optimize or {}).get("objective")))
        return obj.unit if obj is not None else ""
    return METRIC_UNITS.get(metric, UNITS.get(metric.removeprefix("opt_"), ""))


def summary(study: Study, rows: list[dict[str, str]]) -> dict[str, Any]:
    """Mean, min and max of the key metrics over the finished cases, with the number of
    cases each is over (``cases``). Cases with an error and optimizations that did not end
    optimal are left out (:func:`left_out` names them)."""
    out: dict[str, Any] = {}
    keys = plot_metrics(study) + (("seat_wrms",) if study.kind == "optimize" else ())
    kept = [r for r in rows if _why_left_out(study, r) is None]
    for m in dict.fromkeys(keys):
        vals = [_num(r.get(m)) for r in kept]
        vals = [v for v in vals if math.isfinite(v)]
        if vals:
            out[m] = {"mean": sum(vals) / len(vals), "min": min(vals), "max": max(vals),
                      "unit": _unit(study, m), "cases": len(vals)}
    return out
