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
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

#: Inline style of the HTML report (no external resource).
_STYLE = ("body{font-family:sans-serif;max-width:60em;margin:2em auto;padding:0 1em;color:#222}"
          "table{border-collapse:collapse;margin:0.5em 0 1.2em}"
          "th,td{border:1px solid #bbb;padding:0.25em 0.6em;text-align:right}"
          "th:first-child,td:first-child{text-align:left}th{background:#eee}"
          "img{max-width:100%;height:auto}figure{margin:1em 0}.warn{color:#a40000}")

UNITS = {"b1": "N s/m", "b2": "N s/m", "bt": "N s/m", "k1": "N/m", "k2": "N/m", "kt": "N/m",
         "mp": "kg", "ms": "kg", "mu": "kg"}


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


def num(v: Any, digits: int = 5) -> str:
    """A number with ``digits`` significant digits; ``-`` for None."""
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, (int, float)):
        return f"{v:.{digits}g}"
    return str(v)


def pct(new: Any, old: Any) -> str:
    """The change from ``old`` to ``new`` in %, signed."""
    if new is None or old in (None, 0):
        return "-"
    return f"{100.0 * (new / old - 1.0):+.2f}%"


def to_html(title: str, blocks: Sequence[Block]) -> str:
    """Self-contained HTML: figures as data URIs, an inline stylesheet, nothing fetched."""
    esc = html.escape
    out = ["<!DOCTYPE html>", '<html lang="en">', "<head>", '<meta charset="utf-8">',
           f"<title>{esc(title)}</title>", f"<style>{_STYLE}</style>", "</head>", "<body>",
           f"<h1>{esc(title)}</h1>"]
    for b in blocks:
        if b.kind == "h":
            out.append(f"<h2>{esc(b.text)}</h2>")
        elif b.kind == "p":
            cls = f' class="{b.css}"' if b.css else ""
            out.append(f"<p{cls}>{esc(b.text)}</p>")
        elif b.kind == "table":
            out.append("<table>")
            out.append("<tr>" + "".join(f"<th>{esc(h)}</th>" for h in b.header) + "</tr>")
            for r in b.rows:
                out.append("<tr>" + "".join(f"<td>{esc(c)}</td>" for c in r) + "</tr>")
            out.append("</table>")
        elif b.kind == "figure":
            data = base64.b64encode(b.path.read_bytes()).decode("ascii")
            out.append(f'<figure><img alt="{esc(b.text)}" src="data:image/png;base64,{data}">'
                       f"<figcaption>{esc(b.text)} ({esc(b.path.name)})</figcaption></figure>")
    out += ["</body>", "</html>"]
    return "\n".join(out) + "\n"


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
    """A plain folder with the ``path(name)`` of :class:`optimizer.output.OutputDir`."""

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
def optimize_blocks(doc: Mapping[str, Any], out, figures: Sequence[tuple[str, str]]) -> list[Block]:
    """The report of one ``qcar optimize`` run from its ``optimum.json`` document."""
    ok = doc.get("status") == "optimal"
    o = doc["objective"]
    blocks = [para(f"Status: {doc.get('status')}. {doc.get('message', '')}",
                   "" if ok else "warn")]
    blocks += scenario_blocks(doc)
    blocks.append(heading("Nominal against optimal"))
    last = doc.get("last_iterate") or {}
    params = doc.get("parameters") if ok else last.get("parameters")
    label = "optimal" if ok else "last point (not an optimum)"
    opt_obj = o.get("optimal") if ok else last.get("objective")
    rows = [(f"objective {o['name']}", num(o["nominal"]), num(opt_obj), pct(opt_obj, o["nominal"]),
             o.get("unit", ""))]
    for n, v in (params or {}).items():
        nom = doc["nominal_parameters"][n]
        rows.append((n, num(nom), num(v), pct(v, nom), UNITS.get(n, "")))
    blocks.append(table(("quantity", "nominal", label, "change", "unit"), rows))
    blocks.append(heading("Limits and margins"))
    rows = []
    for c in doc.get("constraints", []):
        val = c.get("optimal") if ok else (last.get("constraints") or {}).get(c["name"])
        margin = "-" if val is None else f"{100.0 * (1.0 - val / c['limit']):+.2f}%"
        rows.append((c["name"], num(c["limit"]), c.get("limit_source", ""), num(c["nominal"]), num(val),
                     margin, "yes" if (ok and c.get("active")) else "", c.get("unit", "")))
    blocks.append(table(("limit", "value", "source", "nominal", label, "margin", "active", "unit"), rows))
    blocks.append(para("Margin = 1 - value / limit: positive inside the limit."))
    blocks.append(heading("Parameters at a bound"))
    at = doc.get("parameters_at_bound")
    if at is None:
        bounds = doc.get("bounds") or {}
        at = {n: ("lower" if abs(v - bounds[n][0]) <= 1e-6 * abs(bounds[n][0] or 1) else "upper")
              for n, v in (params or {}).items() if n in bounds and
              min(abs(v - bounds[n][0]), abs(v - bounds[n][1])) <= 1e-6 * max(abs(bounds[n][1]), 1.0)}
    if at:
        blocks.append(table(("parameter", "bound"), sorted((k, str(v)) for k, v in dict(at).items())))
    else:
        blocks.append(para("None: every design variable lies strictly inside its bounds "
                           + ", ".join(f"{n} {num(lo)}..{num(hi)}"
                                       for n, (lo, hi) in (doc.get("bounds") or {}).items()) + "."))
    val = doc.get("validation")
    if val:
        blocks.append(heading("Validation on unseen roads"))
        blocks += _validation_blocks(val)
    v = doc.get("verification") or {}
    blocks.append(heading("Verification"))
    blocks.append(para(f"Re-simulated objective {num(v.get('objective_resimulated'), 6)}, solver "
                       f"{num(v.get('objective_solver'), 6)} (relative difference "
                       f"{num(100 * (v.get('rel_error') or 0.0), 3)}%); {v.get('simulator', '')}."))
    blocks += warning_blocks(doc.get("warnings"))
    blocks += figure_blocks(out, figures)
    return blocks


def _validation_blocks(val: Any) -> list[Block]:
    """Validation results as a table when they are a list of records, else as text."""
    if isinstance(val, Mapping):
        rows = [(k, num(v) if not isinstance(v, (dict, list)) else str(v)) for k, v in val.items()]
        return [table(("field", "value"), rows)]
    if isinstance(val, list) and val and isinstance(val[0], Mapping):
        keys = list(dict.fromkeys(k for r in val for k in r))
        return [table(keys, [[num(r.get(k)) for k in keys] for r in val])]
    return [para(str(val))]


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
def study_blocks(doc: Mapping[str, Any], out, figures: Sequence[tuple[str, str]]) -> list[Block]:
    """The report of a ``qcar study`` run from its ``study.json`` document."""
    c = doc.get("counts") or {}
    st = doc.get("study") or {}
    blocks = [para(f"Study {st.get('name')} ({st.get('kind')}, model {st.get('model')}): "
                   f"{c.get('rows')} of {c.get('cases')} cases, status {doc.get('status')}.")]
    if st.get("description"):
        blocks.append(para(str(st["description"])))
    blocks += [para(f"Note: {n}") for n in doc.get("notes") or []]
    summ = doc.get("summary") or {}
    if summ:
        blocks.append(heading("Summary"))
        blocks.append(table(("metric", "mean", "min", "max", "unit"),
                            [(k, num(s.get("mean")), num(s.get("min")), num(s.get("max")), s.get("unit", ""))
                             for k, s in summ.items()]))
    for name, tab in (doc.get("tables") or {}).items():
        if isinstance(tab, list) and tab and isinstance(tab[0], Mapping):
            keys = list(dict.fromkeys(k for r in tab for k in r))
            blocks += [heading(f"Table: {name}"), table(keys, [[num(r.get(k)) for k in keys] for r in tab])]
    counts = doc.get("warnings") or {}
    blocks.append(heading("Warnings"))
    if counts:
        blocks += [para(f"{n} of {c.get('rows')} cases: {code.replace('_', ' ')} (see the warnings "
                        "column of cases.csv)", "warn") for code, n in counts.items()]
    else:
        blocks.append(para("None."))
    blocks += figure_blocks(out, figures)
    return blocks
