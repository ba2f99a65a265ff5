"""``report.html`` and ``report.md``: one run, readable offline and ready to publish.

A report is a list of plain blocks (heading, paragraph, table, figure) built
from a result document (``optimum.json``, ``pareto.json``, ``study.json``)
and rendered twice: as self-contained HTML (every figure embedded as a
base64 PNG, no script, no stylesheet or font from the network) and as
Markdown that links the PNG files beside it. Both renderings are pure
functions of the blocks, so the same run gives the same bytes.
"""
from __future__ import annotations

import base64
import html
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..solvers.solution import is_active

#: Inline style of the HTML report (no external resource). Every table sits in its own
#: horizontally scrolling box, so a wide table never widens the page (e.g. at 420 px).
_STYLE = ("body{font-family:sans-serif;max-width:60em;margin:2em auto;padding:0 1em;color:#222}"
          ".scroll{overflow-x:auto;max-width:100%;margin:0.5em 0 1.2em}"
          "table{border-collapse:collapse}"
          "th,td{border:1px solid #bbb;padding:0.25em 0.6em;text-align:right}"
          "td{white-space:nowrap}td.t{text-align:left}"
          "th:first-child,td:first-child{text-align:left}th{background:#eee}"
          "p,figcaption{overflow-wrap:anywhere}"
          "img{max-width:100%;height:auto}figure{margin:1em 0}.warn{color:#a40000}")

#: Significant digits of the numbers in a report (CSV and JSON files keep full precision).
DIGITS = 4

UNITS = {"b1": "N s/m", "b2": "N s/m", "bt": "N s/m", "k1": "N/m", "k2": "N/m", "kt": "N/m",
         "mp": "kg", "ms": "kg", "mu": "kg",
         "b1_rebound": "N s/m", "b2_rebound": "N s/m", "stop_gap_compression": "m",
         "stop_gap_rebound": "m", "stop_k": "N/m", "curve_rebound_scale": "-",
         "curve_compression_scale": "-",
         "c_sky": "N s/m", "c_ground": "N s/m", "c_min": "N s/m", "c_max": "N s/m"}


@dataclass(frozen=True)
class Block:
    """One report element: ``kind`` is ``h`` (heading), ``p``, ``table`` or ``figure``."""

    kind: str
    text: str = ""
    header: tuple[str, ...] = ()
    rows: tuple[tuple[str, ...], ...] = ()
    path: Path | None = None
    css: str = ""


def heading(text: str) -> Block:
    """A section heading."""
    return Block("h", text)


def para(text: str, css: str = "") -> Block:
    """A paragraph (plain text)."""
    return Block("p", text, css=css)


def table(header: Sequence[str], rows: Iterable[Sequence[Any]]) -> Block:
    """A table of already formatted cells."""
    return Block("table", header=tuple(header), rows=tuple(tuple(str(c) for c in r) for r in rows))


def figure(path: Path, caption: str) -> Block:
    """A PNG figure (embedded in HTML, linked in Markdown)."""
    return Block("figure", caption, path=Path(path))


def num(v: Any, digits: int = DIGITS) -> str:
    """A number with ``digits`` significant digits (plain notation from 1e-4 to 1e6, never
    ``-0``); ``-`` for None and a non-finite value; a numeric string is formatted too."""
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, str):
        try:
            v = float(v)
        except ValueError:
            return v or "-"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            return "-" if math.isnan(v) else ("inf" if v > 0 else "-inf")
        if v == 0:
            return "0"
        mag = math.floor(math.log10(abs(v)))
        if -4 <= mag < 6:
            dec = max(digits - 1 - mag, 0)
            text = f"{round(v, dec):.{dec}f}"
            if "." in text:
                text = text.rstrip("0").rstrip(".")
            return "0" if float(text) == 0 else text
        mant, exp = f"{v:.{digits - 1}e}".split("e")
        return f"{mant.rstrip('0').rstrip('.')}e{exp}"
    return str(v)


#: Changes smaller than this (in %) are shown as ``0%``: far below every tolerance of qcar (0.1%).
PCT_ZERO = 5e-5


def signed_pct(x: float | None, decimals: int = 2) -> str:
    """``x`` (already in %) signed, with ``decimals`` decimals. A change too small for them is
    shown with one significant digit (``-0.004%``), never as ``-0.00%``; one below
    :data:`PCT_ZERO` is ``0%``."""
    if x is None or not math.isfinite(x):
        return "-"
    if abs(x) < PCT_ZERO:
        return "0%"
    if round(x, decimals) == 0:
        return f"{x:+.1g}%"
    return f"{x:+.{decimals}f}%"


def pct(new: Any, old: Any) -> str:
    """The change from ``old`` to ``new`` in %, signed (:func:`signed_pct`)."""
    if new is None or old in (None, 0):
        return "-"
    return signed_pct(100.0 * (new / old - 1.0))


def to_html(title: str, blocks: Sequence[Block]) -> str:
    """Self-contained HTML: figures as data URIs, an inline stylesheet, nothing fetched."""
    esc = html.escape
    out = ["<!DOCTYPE html>", '<html lang="en">', "<head>", '<meta charset="utf-8">',
           '<meta name="viewport" content="width=device-width, initial-scale=1">',
           f"<title>{esc(title)}</title>", f"<style>{_STYLE}</style>", "</head>", "<body>",
           f"<h1>{esc(title)}</h1>"]
    for b in blocks:
        if b.kind == "h":
            out.append(f"<h2>{esc(b.text)}</h2>")
        elif b.kind == "p":
            cls = f' class="{b.css}"' if b.css else ""
            out.append(f"<p{cls}>{esc(b.text)}</p>")
        elif b.kind == "table":
            out.append('<div class="scroll"><table>')
            out.append("<tr>" + "".join(f"<th>{esc(h)}</th>" for h in b.header) + "</tr>")
            for r in b.rows:
                out.append("<tr>" + "".join(f"<td>{esc(c)}</td>" if _numeric(c) else
                                            f'<td class="t">{esc(c)}</td>' for c in r) + "</tr>")
            out.append("</table></div>")
        elif b.kind == "figure":
            data = base64.b64encode(b.path.read_bytes()).decode("ascii")
            out.append(f'<figure><img alt="{esc(b.text)}" src="data:image/png;base64,{data}">'
                       f"<figcaption>{esc(b.text)} ({esc(b.path.name)})</figcaption></figure>")
    out += ["</body>", "</html>"]
    return "\n".join(out) + "\n"


def _numeric(cell: str) -> bool:
    """A number, a change in % or an empty cell (right-aligned); text is left-aligned."""
    try:
        float(cell.removesuffix("%"))
    except ValueError:
        return cell in ("", "-")
    return True


def _md_cell(text: str) -> str:
    return text.replace("|", "\\|")


def to_markdown(title: str, blocks: Sequence[Block]) -> str:
    """Markdown with the figures linked by file name (they sit beside the report)."""
    out = [f"# {title}", ""]
    for b in blocks:
        if b.kind == "h":
            out += [f"## {b.text}", ""]
        elif b.kind == "p":
            out += [b.text, ""]
        elif b.kind == "table":
            out.append("| " + " | ".join(_md_cell(h) for h in b.header) + " |")
            out.append("|" + "---|" * len(b.header))
            out += ["| " + " | ".join(_md_cell(c) for c in r) + " |" for r in b.rows]
            out.append("")
        elif b.kind == "figure":
            out += [f"![{b.text}]({b.path.name})", ""]
    return "\n".join(out)


class Folder:
    """A plain folder with the ``path(name)`` of :class:`optimizer.outputs.output.OutputDir`."""

    def __init__(self, root: Path) -> None:
        self.root = Path(root)

    def path(self, name: str) -> Path:
        """``root / name``."""
        return self.root / name


def write(out, title: str, blocks: Sequence[Block]) -> list[str]:
    """Write ``report.html`` and ``report.md`` through the output folder ``out``; returns the names."""
    from .output import write_text

    write_text(out.path("report.html"), to_html(title, blocks))
    write_text(out.path("report.md"), to_markdown(title, blocks))
    return ["report.html", "report.md"]


# --------------------------------------------------------------------------- shared sections
def scenario_blocks(doc: Mapping[str, Any]) -> list[Block]:
    """The scenario and model of a result document."""
    sc = doc.get("scenario") or {}
    rows = [("model", doc.get("model", "-"), "")]
    units = {"speed_kmh": "km/h", "duration_s": "s", "dt": "s", "lead_in_s": "s"}
    rows += [(k, num(v) if not isinstance(v, str) else v, units.get(k, "")) for k, v in sc.items()]
    return [heading("Scenario"), table(("field", "value", "unit"), rows)]


def warning_blocks(warnings: Sequence[Mapping[str, Any]] | None) -> list[Block]:
    """The validity warnings, or a line saying there are none."""
    blocks = [heading("Warnings")]
    if not warnings:
        return blocks + [para("None: the tyre stays on the road, and the road and the Wk band are "
                              "resolved by the sampling.")]
    return blocks + [para(f"Warning ({w.get('code')}): {w.get('message')}", "warn") for w in warnings]


def figure_blocks(out, names: Sequence[tuple[str, str]]) -> list[Block]:
    """Figures that exist in the output folder, with captions."""
    blocks = [figure(out.path(n), cap) for n, cap in names if out.path(n).is_file()]
    return ([heading("Plots")] + blocks) if blocks else []


# --------------------------------------------------------------------------- qcar optimize


def _statistic_blocks(doc: Mapping[str, Any]) -> list[Block]:
    """What the numbers of the tables are: stationary values (peaks as K sigma) or one record's."""
    st = doc.get("statistic")
    sc = doc.get("scenario") or {}
    record = (f"one record of the scenario ({sc.get('road')}, seed {sc.get('seed')}, "
              f"{num(sc.get('duration_s'))} s at {num(sc.get('speed_kmh'))} km/h)")
    if st and st.get("name") == "stationary":
        return [para(f"Statistic: stationary. The objective and limit values in these tables are long-run "
                     f"values on ISO 8608 class {st.get('road_class')} (Lyapunov): r.m.s. values are "
                     f"sigma and peaks are {num(st.get('sigma'))} sigma (Gaussian exceedance "
                     f"{num(100 * float(st.get('exceedance_probability') or 0.0), 3)}%). The plots show "
                     f"{record} of each design: their a_w values are that record's r.m.s. values and "
                     "differ from the stationary ones.")]
    return [para(f"Statistic: record. Every value is over {record}, after a "
                 f"{num(sc.get('lead_in_s'))} s lead-in: r.m.s. values over the record, peaks as its "
                 "largest absolute values; the plots show the same record.")]


def optimize_blocks(doc: Mapping[str, Any], out, figures: Sequence[tuple[str, str]]) -> list[Block]:
    """The report of one ``qcar optimize`` run from its ``optimum.json`` document."""
    ok = doc.get("status") == "optimal"
    o = doc["objective"]
    stationary = (doc.get("statistic") or {}).get("name") == "stationary"
    blocks = [para(f"Status: {doc.get('status')}. {doc.get('message', '')}",
                   "" if ok else "warn")]
    blocks += _statistic_blocks(doc)
    blocks += scenario_blocks(doc)
    blocks.append(heading("Nominal against optimal"))
    last = doc.get("last_iterate") or {}
    params = doc.get("parameters") if ok else last.get("parameters")
    label = "optimal" if ok else "last point (not an optimum)"
    stat = " (stationary)" if stationary else ""
    opt_obj = o.get("optimal") if ok else last.get("objective")
    obj_name = f"objective {o['name']}" + (f", {doc['aggregate']} over the load cases"
                                           if doc.get("scenarios") else "")
    rows = [(obj_name, num(o["nominal"]), num(opt_obj), pct(opt_obj, o["nominal"]), o.get("unit", ""))]
    for n, v in (params or {}).items():
        nom = doc["nominal_parameters"][n]
        rows.append((n, num(nom), num(v), pct(v, nom), UNITS.get(n, "")))
    blocks.append(table(("quantity", f"nominal{stat}", f"{label}{stat}", "change", "unit"), rows))
    blocks.append(heading("Limits and margins"))
    if doc.get("scenarios"):
        blocks.append(para(f"The worst case's, {doc.get('worst_case')}; every load case's are below."))
    rows = []
    for c in doc.get("constraints", []):
        val = c.get("optimal") if ok else (last.get("constraints") or {}).get(c["name"])
        margin = "-" if val is None else signed_pct(100.0 * (1.0 - val / c["limit"]))
        rows.append((c["name"], num(c["limit"]), c.get("limit_source", ""), num(c["nominal"]), num(val),
                     margin, "yes" if (ok and c.get("active")) else "", c.get("unit", "")))
    blocks.append(table(("limit", "value", "source", f"nominal{stat}", f"{label}{stat}", "margin", "active",
                         "unit"), rows))
    blocks.append(para("Margin = 1 - value / limit: positive inside the limit."))
    if doc.get("scenarios"):
        blocks += _load_case_blocks(doc)
    blocks += element_blocks(doc.get("vehicle") or {}, doc if ok else {})
    if doc.get("control"):
        blocks += _control_blocks(doc["control"], ok)
    else:
        blocks.append(heading("Parameters at a bound"))
        blocks += _at_bound_blocks(doc, params)
    val = doc.get("validation")
    if val:
        blocks.append(heading("Validation on unseen roads"))
        blocks += _validation_blocks(val, doc)
    blocks += _verification_blocks(doc)
    blocks += warning_blocks(doc.get("warnings"))
    blocks += figure_blocks(out, figures)
    return blocks


def element_blocks(vehicle: Mapping[str, Any], counts: Mapping[str, Any]) -> list[Block]:
    """The nonlinear elements of a car (``vehicle``: its recorded parameters) as a table of
    value, unit and meaning (a damper table by its points and range), with the optimum's stop
    and lift-off counts from ``counts`` (``optimum.json``'s ``stops`` and ``tire``); none for a
    linear car."""
    from qcar.models.parameters import NONLINEAR_DESCRIPTIONS, NONLINEAR_UNITS

    names = [n for n in NONLINEAR_UNITS if n in vehicle]
    if not names or names == ["tire_lift_off"] and not vehicle["tire_lift_off"]:
        return []
    rows = []
    for n in names:
        v = vehicle[n]
        if n == "damper_curve":
            vs, fs = [p[0] for p in v], [p[1] for p in v]
            shown = (f"{len(vs)} points, {num(vs[0])} to {num(vs[-1])} m/s, "
                     f"{num(fs[0])} to {num(fs[-1])} N (replaces b2 v)")
            rows.append((n, shown, NONLINEAR_UNITS[n], NONLINEAR_DESCRIPTIONS[n]))
        else:
            rows.append((n, num(v), NONLINEAR_UNITS[n], NONLINEAR_DESCRIPTIONS[n]))
    out = [heading("Nonlinear elements"), table(("element", "value", "unit", "meaning"), rows)]
    facts = []
    if "stops" in counts:
        facts.append(f"bump stops hit {counts['stops'].get('hits')} times, engaged "
                     f"{num(counts['stops'].get('time_s'))} s")
    if "lift_offs" in (counts.get("tire") or {}):
        facts.append(f"the tyre left the road {counts['tire'].get('lift_offs')} times, airborne "
                     f"{num(counts['tire'].get('airborne_s'))} s")
    if facts:
        out.append(para("The optimum, simulated exactly: " + "; ".join(facts) + "."))
    return out


def _control_blocks(control: Mapping[str, Any], ok: bool) -> list[Block]:
    """The actuator's figures of a controlled car (``optimum.json`` ``control``), as a table."""
    rows = [(k, num(v), CONTROL_UNITS.get(k, "")) for k, v in control.get("parameters", {}).items()]
    rows += [(k, num(control[k]), unit) for k, unit in CONTROL_UNITS.items()
             if k in control and k not in control.get("parameters", {})]
    out = [heading("Control"), para(f"Control law: {control.get('spec', '')}. The power the actuator "
                                    "delivers is P = -d v (positive when it adds energy), v = x2' - x3'.")]
    if ok:
        out.append(table(("quantity", "value", "unit"), rows))
    return out


#: Units of the ``control`` figures of ``optimum.json``.
CONTROL_UNITS = {"force_max": "N", "rate_max": "N/s", "force_rms": "N", "force_peak": "N",
                 "power_mean": "W", "energy_supplied_J": "J", "energy_net_J": "J"}


def _units_of(doc: Mapping[str, Any]) -> dict[str, str]:
    """Unit of the objective (``objective``) and of each constraint, from the document."""
    units = {"objective": str(doc["objective"].get("unit", ""))}
    units.update({c["name"]: str(c.get("unit", "")) for c in doc.get("constraints", [])})
    return units


def _with_unit(name: str, unit: str) -> str:
    return f"{name} ({unit})" if unit and unit != "-" else name


def _load_case_blocks(doc: Mapping[str, Any]) -> list[Block]:
    """One row per load case: its objective, each constraint's value against its limit, which
    bind (within 0.1% of the limit) and the worst case marked."""
    cases = doc.get("scenarios") or []
    units = _units_of(doc)
    names = list(dict.fromkeys(c["name"] for case in cases for c in case.get("constraints", [])))
    header = ("load case", "weight", _with_unit("objective nominal", units["objective"]),
              _with_unit("objective optimal", units["objective"]), "change",
              *[_with_unit(f"{n} optimal / limit", units.get(n, "")) for n in names], "binding", "worst case")
    rows = []
    for case in cases:
        obj = case.get("objective") or {}
        cons = {c["name"]: c for c in case.get("constraints", [])}
        binds = [n for n, c in cons.items()
                 if c.get("optimal") is not None and is_active(c["optimal"], c["limit"])]
        over = [n for n, c in cons.items() if c.get("ok") is False]
        rows.append((case.get("name", ""), num(case.get("weight")), num(obj.get("nominal")),
                     num(obj.get("optimal")), pct(obj.get("optimal"), obj.get("nominal")),
                     *[(f"{num(cons[n].get('optimal'))} / {num(cons[n]['limit'])}" if n in cons else "-")
                       for n in names],
                     ", ".join(binds + [f"{n} VIOLATED" for n in over if n not in binds]) or "none",
                     "worst" if case.get("name") == doc.get("worst_case") else ""))
    return [heading("Load cases"),
            para(f"{len(cases)} load cases, one shared design; the objective is their "
                 f"{doc.get('aggregate', 'mean')}. A constraint binds within 0.1% of its limit."),
            table(header, rows)]


def _at_bound_blocks(doc: Mapping[str, Any], params: Mapping[str, float] | None) -> list[Block]:
    """The design variables on a bound, as a table (name, which bound, its value, the value)."""
    bounds = doc.get("bounds") or {}
    at = doc.get("parameters_at_bound")
    if at is None:
        from ..formulation.bounds import parameters_at_bound

        at = parameters_at_bound(params or {}, {n: tuple(b) for n, b in bounds.items()})
    if at:
        return [table(("parameter", "bound", "bound value", "value", "unit"),
                      [(n, str(r.get("bound", "")), num(r.get("limit")), num(r.get("value")),
                        UNITS.get(n, "")) for n, r in dict(at).items()])]
    return [para("None: every design variable lies strictly inside its bounds."),
            table(("parameter", "lower bound", "upper bound", "unit"),
                  [(n, num(lo), num(hi), UNITS.get(n, "")) for n, (lo, hi) in bounds.items()])]


def _validation_blocks(val: Mapping[str, Any], doc: Mapping[str, Any]) -> list[Block]:
    """The validation on unseen seeds as tables: the gains, the counts (as warnings when not 0)
    and one row per seed."""
    if "skipped" in val:
        return [para(f"Skipped: {val['skipped']}")]
    units = _units_of(doc)
    seeds = list(val.get("seeds") or [])
    n = len(seeds)
    g = val.get("improvement_pct") or {}
    blocks = [para(f"Nominal and optimum simulated on {n} unseen seeds ({', '.join(map(str, seeds))}) of the "
                   "same road class, band, speed, duration and sampling; training seed "
                   f"{', '.join(map(str, val.get('training_seeds') or []))}.")]
    blocks.append(table(("improvement of the objective", "value"), [
        ("training record", signed_pct(val.get("training_improvement_pct"), 1)),
        ("unseen seeds, mean", signed_pct(g.get("mean"), 1)),
        ("unseen seeds, min", signed_pct(g.get("min"), 1)),
        ("unseen seeds, max", signed_pct(g.get("max"), 1))]))
    exceeding, raising = val.get("seeds_exceeding_limit_nominal_met"), val.get("seeds_raising_a_constraint")
    if val.get("warning"):
        blocks.append(para(f"Warning: {val['warning']}.", "warn"))
    if exceeding:
        blocks.append(para(f"Warning: the optimum exceeds a limit that the nominal design met on {exceeding} "
                           f"of {n} unseen seeds (column exceeded).", "warn"))
    if raising:
        blocks.append(para(f"Warning: the optimum raises a constrained measure above the nominal's own "
                           f"value on {raising} of {n} unseen seeds (column raised).", "warn"))
    per = list(val.get("per_seed") or [])
    names = [k for k in (per[0]["nominal"] if per else {}) if k != "objective"]
    header = ["seed", _with_unit("objective nominal", units["objective"]),
              _with_unit("objective optimal", units["objective"]), "improvement"]
    for k in names:
        header += [_with_unit(f"{k} nominal", units.get(k, "")), _with_unit(f"{k} optimal", units.get(k, ""))]
    header += ["exceeded", "raised"]
    rows = []
    for r in per:
        cells = [str(r.get("seed")), num(r["nominal"].get("objective")), num(r["optimal"].get("objective")),
                 signed_pct(r.get("improvement_pct"), 1)]
        for k in names:
            cells += [num(r["nominal"].get(k)), num(r["optimal"].get(k))]
        cells += [", ".join(r.get("exceeded") or []) or "none", ", ".join(r.get("raised") or []) or "none"]
        rows.append(cells)
    blocks.append(table(header, rows))
    return blocks


def _verification_blocks(doc: Mapping[str, Any]) -> list[Block]:
    """The re-evaluation of the optimum and, for the stationary statistic, the long simulation."""
    v = doc.get("verification") or {}
    stationary = (doc.get("statistic") or {}).get("name") == "stationary"
    what = "numpy Lyapunov" if stationary else "re-simulated"
    blocks = [heading("Verification"),
              para(f"Objective {what} {num(v.get('objective_resimulated'), 6)}, solver "
                   f"{num(v.get('objective_solver'), 6)} (relative difference "
                   f"{num(100 * (v.get('rel_error') or 0.0), 3)}%); {v.get('simulator', '')}.")]
    sim = v.get("simulation")
    if isinstance(sim, Mapping) and sim.get("designs"):
        blocks.append(para(f"Long simulation, {num(sim.get('duration_s'))} s (one road period): every r.m.s. "
                           f"value within {num(100 * float(sim.get('tolerance') or 0.0))}% of the Lyapunov "
                           f"value: {'yes' if sim.get('ok') else 'NO'}.", "" if sim.get("ok") else "warn"))
        rows = []
        for design, d in zip(("nominal", "optimal"), sim["designs"]):
            for m, r in d.items():
                unit = "N" if m.startswith("tire") else "m" if "defl" in m else "m/s^2"
                rows.append((design, m, num(r.get("lyapunov")), num(r.get("simulated")), unit,
                             f"{num(100 * (r.get('rel_error') or 0.0), 2)}%"))
        blocks.append(table(("design", "r.m.s. value", "Lyapunov", "simulated", "unit", "|difference|"),
                            rows))
    return blocks


# --------------------------------------------------------------------------- qcar pareto
def pareto_blocks(doc: Mapping[str, Any], out, figures: Sequence[tuple[str, str]]) -> list[Block]:
    """The report of a ``qcar pareto`` run from its ``pareto.json`` document."""
    t, o = doc["tradeoff"], doc["objective"]
    blocks = [para(f"Status: {doc.get('status')}. Trade-off of {o['name']} ({o.get('unit')}) against "
                   f"the limit on {t['name']} ({t.get('unit')}), {doc.get('points')} points over "
                   f"{num(t['range'][0])}..{num(t['range'][1])}.")]
    blocks += scenario_blocks(doc)
    nom = doc.get("nominal") or {}
    blocks.append(heading("Front against nominal"))
    pnames = list(nom.get("parameters") or {})
    rows = [("nominal", "-", num(nom.get("tradeoff_value")), num(nom.get("objective")), "-",
             *[num(v) for v in (nom.get("parameters") or {}).values()], "")]
    for p in doc.get("front", []):
        rows.append((str(p["point"]), num(p["tradeoff_limit"]), num(p.get("tradeoff_value")),
                     num(p.get("objective")), pct(p.get("objective"), nom.get("objective")),
                     *[num((p.get("parameters") or {}).get(n)) for n in pnames],
                     p["status"] + (" (dominated)" if p.get("dominated") else "")))
    blocks.append(table(("point", f"limit ({t.get('unit')})", f"{t['name']} ({t.get('unit')})",
                         f"{o['name']} ({o.get('unit')})", "change", *[f"{n} ({UNITS.get(n, '')})"
                                                                      for n in pnames], "status"), rows))
    blocks.append(heading("Limits held"))
    blocks.append(table(("limit", "value", "source", "nominal", "unit"),
                        [(c["name"], num(c["limit"]), c.get("limit_source") or "", num(c["nominal"]),
                          c.get("unit", "")) for c in doc.get("limits", [])]))
    blocks += warning_blocks(doc.get("warnings"))
    blocks += figure_blocks(out, figures)
    return blocks


# --------------------------------------------------------------------------- qcar study
#: Quantity names and units of the paper-layout variation table's metrics.
_VARIATION_METRICS = (("seat_acc_max", "peak seat acceleration", "m/s^2"),
                      ("seat_acc_rms", "r.m.s. seat acceleration", "m/s^2"),
                      ("seat_disp_max", "peak seat displacement", "m"),
                      ("seat_disp_rms", "r.m.s. seat displacement", "m"))


def _counts_table(c: Mapping[str, Any]) -> Block:
    rows = [("cases in the study", c.get("cases")), ("rows in cases.csv", c.get("rows")),
            ("run now", c.get("run")), ("resumed", c.get("resumed")),
            ("failed (an error)", c.get("failed")), ("infeasible", c.get("infeasible", 0)),
            ("lost with a worker", c.get("lost"))]
    return table(("count", "cases"), [(k, num(v)) for k, v in rows if v is not None])


def _variation_table(name: str, rows: Sequence[Mapping[str, Any]]) -> list[Block]:
    """A paper-layout table: per row ours, and with a reference the paper's and the difference in %."""
    from qcar.models.parameters import UNITS as PUNITS

    unit = PUNITS.get(name, "")
    header = ("row", _with_unit(name, unit), "", *[f"{q} ({u})" for _, q, u in _VARIATION_METRICS])
    out = []
    for r in rows:
        out.append((str(r.get("row", "")), num(r.get(name)), "qcar",
                    *[num(r.get(m)) for m, _, _ in _VARIATION_METRICS]))
        if any(f"paper_{m}" in r for m, _, _ in _VARIATION_METRICS):
            out.append(("", "", "paper", *[num(r.get(f"paper_{m}")) for m, _, _ in _VARIATION_METRICS]))
            diffs = []
            for m, _, _ in _VARIATION_METRICS:
                d = r.get(f"rel_diff_{m}")
                try:
                    diffs.append(signed_pct(100.0 * float(d), 1))
                except (TypeError, ValueError):
                    diffs.append("-")
            out.append(("", "", "difference", *diffs))
    blocks = [heading(f"Table: {name}"), table(header, out)]
    if any(f"paper_{m}" in r for r in rows for m, _, _ in _VARIATION_METRICS):
        blocks.append(para("Difference = qcar / paper - 1, in %. table_" + name + ".csv holds the full "
                           "precision (relative differences as fractions)."))
    return blocks


def _study_load_cases(doc: Mapping[str, Any], out) -> list[Block]:
    """Per study case with load cases: one row per load case from cases.csv (its objective,
    which constraints bind, the worst case marked) and the limits every case holds."""
    import csv

    st = doc.get("study") or {}
    opt = st.get("optimize") or {}
    scenarios = opt.get("scenarios") or []
    path = out.path("cases.csv")
    if not scenarios or not path.is_file():
        return []
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    limits = opt.get("limits") or {}
    from ..formulation.objectives import CONSTRAINTS, OBJECTIVES
    from ..formulation.scenarios import case_name

    unit = getattr(OBJECTIVES.get(str(opt.get("objective"))), "unit", "")
    blocks = [heading("Load cases"),
              para(f"{len(scenarios)} load cases, one shared design; the objective is their "
                   f"{opt.get('aggregate', 'mean')}. Limits in every case: "
                   + (", ".join(f"{n} <= {num(v)}" + (f" {CONSTRAINTS[n].unit}" if n in CONSTRAINTS
                                                      and CONSTRAINTS[n].unit != "-" else "")
                                for n, v in limits.items()) or "the nominal design's own values")
                   + f" ({opt.get('statistic', 'record')} statistic). A constraint binds within 0.1% of "
                     "its limit.")]
    for row in rows:
        fields = [f for f in st.get("fields") or [] if f in row]
        title = f"case {row.get('case_id')}" + (" (" + ", ".join(f"{f} {row[f]}" for f in fields) + ")"
                                                if fields else "")
        if row.get("error") or row.get("status") != "optimal":
            blocks.append(para(f"{title}: {row.get('status') or 'error'} {row.get('error', '')}".rstrip()
                               + "; no optimum.", "warn"))
            continue
        body = []
        for i, sc in enumerate(scenarios, 1):
            name = case_name(sc, i)
            nom = row.get(f"scenario_{i}_objective_nominal")
            opt_v = row.get(f"scenario_{i}_objective_optimal")
            try:
                change = pct(float(opt_v), float(nom))
            except (TypeError, ValueError):
                change = "-"
            body.append((name, num(sc.get("weight", 1)), num(nom), num(opt_v), change,
                         (row.get(f"scenario_{i}_active") or "").replace(" ", ", ") or "none",
                         "worst" if name == row.get("worst_case") else ""))
        blocks.append(para(title + ":"))
        blocks.append(table(("load case", "weight", _with_unit("objective nominal", unit),
                             _with_unit("objective optimal", unit), "change", "binding", "worst case"), body))
    return blocks


def study_blocks(doc: Mapping[str, Any], out, figures: Sequence[tuple[str, str]]) -> list[Block]:
    """The report of a ``qcar study`` run from its ``study.json`` document."""
    c = doc.get("counts") or {}
    st = doc.get("study") or {}
    bad = (c.get("failed") or 0) + (c.get("infeasible") or 0) + (c.get("lost") or 0)
    blocks = [para(f"Study {st.get('name')} ({st.get('kind')}, model {st.get('model')}): "
                   f"{c.get('rows')} of {c.get('cases')} cases, status {doc.get('status')}"
                   + (f"; {c.get('failed') or 0} failed, {c.get('infeasible') or 0} infeasible, "
                      f"{c.get('lost') or 0} lost" if bad else "")
                   + ".", "warn" if bad else "")]
    if st.get("description"):
        blocks.append(para(str(st["description"])))
    blocks.append(_counts_table(c))
    blocks += element_blocks(st.get("parameters") or {}, {})  # the nonlinear elements every case has
    blocks += [para(f"Note: {n}") for n in doc.get("notes") or []]
    summ = doc.get("summary") or {}
    left = doc.get("summary_left_out") or []
    if summ:
        blocks.append(heading("Summary"))
        kept = (c.get("rows") or 0) - len(left)
        blocks.append(para(f"Over {kept} of {c.get('rows')} cases"
                           + ("; left out: " + "; ".join(f"{x['case']}: {x['reason']}" for x in left)
                              if left else "") + ".", "warn" if left else ""))
        blocks.append(table(("metric", "mean", "min", "max", "unit", "cases"),
                            [(k, num(s.get("mean")), num(s.get("min")), num(s.get("max")), s.get("unit", ""),
                              num(s.get("cases"))) for k, s in summ.items()]))
    blocks += _study_load_cases(doc, out)
    for name, tab in (doc.get("tables") or {}).items():
        if isinstance(tab, list) and tab and isinstance(tab[0], Mapping):
            blocks += _variation_table(name, tab)
    counts = doc.get("warnings") or {}
    blocks.append(heading("Warnings"))
    if counts:
        blocks += [para(f"{n} of {c.get('rows')} cases: {code.replace('_', ' ')} (see the warnings "
                        "column of cases.csv)", "warn") for code, n in counts.items()]
    else:
        blocks.append(para("None."))
    blocks += figure_blocks(out, figures)
    return blocks
