"""report.html and report.md: self-contained, parseable, holding every figure and the key numbers."""
import base64
import json
from html.parser import HTMLParser

import pytest


class Collect(HTMLParser):
    """Every tag with its attributes, and the text, from the standard library's parser."""

    def __init__(self):
        super().__init__()
        self.tags, self.text, self.stack = [], [], []

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))
        if tag not in ("meta", "img", "br", "link"):
            self.stack.append(tag)

    def handle_endtag(self, tag):
        assert self.stack and self.stack[-1] == tag, f"unbalanced </{tag}>"
        self.stack.pop()

    def handle_data(self, data):
        self.text.append(data)


def parse(path):
    p = Collect()
    p.feed(path.read_text(encoding="utf-8"))
    p.close()
    assert p.stack == [], p.stack
    return p


def no_external(p):
    """No attribute anywhere points outside the file (src, href, url(...), @import)."""
    for tag, attrs in p.tags:
        for k, v in attrs.items():
            if k in ("src", "href", "data", "poster", "srcset", "action"):
                assert v.startswith("data:image/png;base64,"), (tag, k, v[:60])
        assert tag not in ("script", "link", "iframe", "object", "embed")
    assert "url(" not in "".join(p.text) and "@import" not in "".join(p.text)


def check_figures(p, out):
    """Every PNG in the folder is embedded once, byte for byte."""
    embedded = [base64.b64decode(a["src"].split(",", 1)[1]) for t, a in p.tags if t == "img"]
    pngs = sorted(out.glob("*.png"))
    assert pngs, "no figures written"
    assert sorted(embedded) == sorted(f.read_bytes() for f in pngs)
    md = (out / "report.md").read_text()
    for f in pngs:
        assert f"]({f.name})" in md



def cells(md, heading):
    """The rows (lists of cells) of the first table under ``## heading`` in a Markdown report."""
    part = md.split(f"## {heading}\n", 1)[1].split("\n## ", 1)[0]
    lines = [ln for ln in part.splitlines() if ln.startswith("|")]
    return [[c.strip() for c in ln.strip("|").split("|")] for ln in lines[2:]]


def no_repr(text):
    """No Python structure printed as such: no dict or list repr anywhere."""
    for needle in ("{'", "['", "': ", "None,", "[{"):
        assert needle not in text, needle


def test_optimize_report(tmp_path, cli):
    out = tmp_path / "o"
    code, so, err = cli("optimize", "--method", "shooting", "--quiet", "--duration", "1", "--lead-in", "0.5",
                        "--out", out)
    assert code == 0, err
    wrote = so.strip().splitlines()[-1]
    assert "wrote" in wrote and "report.html" in wrote and "report.md" in wrote
    p = parse(out / "report.html")
    no_external(p)
    check_figures(p, out)
    doc = json.loads((out / "optimum.json").read_text())
    text = " ".join(p.text)
    md = (out / "report.md").read_text()
    no_repr(text)
    no_repr(md)
    # 4 significant digits in the report (optimum.json keeps full precision)
    for needle in ("Scenario", "Nominal against optimal", "Limits and margins", "Parameters at a bound",
                   "Validation on unseen roads", "Warnings", "m/s^2", "N s/m", "Statistic: record",
                   f"{doc['objective']['nominal']:.4g}", f"{doc['objective']['optimal']:.4g}"):
        assert needle in text, needle
    change = 100 * (doc["objective"]["optimal"] / doc["objective"]["nominal"] - 1)
    assert f"{change:+.2f}%" in text
    margins = {r[0]: r[5] for r in cells(md, "Limits and margins")}
    for c in doc["constraints"]:  # margins computed here from the JSON, never shown as -0.00%
        m = 100 * (1 - c["optimal"] / c["limit"])
        shown = margins[c["name"]]
        assert shown.endswith("%") and not shown.startswith(("-0%", "-0.0")), shown
        assert float(shown[:-1]) == pytest.approx(m, abs=0.005), (c["name"], shown)
    assert "| objective wrms |" in md and f"{change:+.2f}%" in md
    # every parameter at a bound is a table row with its bound and unit
    at = cells(md, "Parameters at a bound")
    for n, r in doc["parameters_at_bound"].items():
        assert [n, r["bound"], f"{r['limit']:.4g}"] == at.pop(0)[:3]
    # the validation: one table row per unseen seed, its findings as warnings
    val = doc["validation"]
    part = md.split("## Validation on unseen roads", 1)[1].split("\n## ", 1)[0]
    rows = [ln for ln in part.splitlines() if ln.startswith("| ") and ln.split("|")[1].strip().isdigit()]
    assert [int(ln.split("|")[1]) for ln in rows] == val["seeds"]
    if val["seeds_raising_a_constraint"]:
        assert (f"Warning: the optimum raises a constrained measure above the nominal's own value on "
                f"{val['seeds_raising_a_constraint']} of {len(val['seeds'])}") in md


@pytest.fixture(scope="module")
def load_cases(tmp_path_factory):
    """A stationary optimize with two load cases (a few seconds): its folder and optimum.json."""
    from conftest import run_cli

    tmp = tmp_path_factory.mktemp("lc")
    cfg = tmp / "lc.toml"
    cfg.write_text('statistic = "stationary"\naggregate = "max"\n[limits]\nsusp_defl = 0.04\n'
                   'seat_defl = 0.03\ntire_load = 0.65\n'
                   '[[scenarios]]\nspeed_kmh = 30\nparameters = { mp = 55 }\n'
                   '[[scenarios]]\nspeed_kmh = 80\nparameters = { mp = 110 }\n')

    class Cap:  # run_cli's capsys: a module fixture has none, so capture here
        def readouterr(self):
            return "", ""

    out = tmp / "o"
    code, _, _ = run_cli(Cap(), "optimize", "--config", cfg, "--quiet", "--out", out)
    assert code == 0
    return out, json.loads((out / "optimum.json").read_text())


def test_stationary_report_names_its_statistic_and_shows_every_load_case(load_cases):
    out, doc = load_cases
    md = (out / "report.md").read_text()
    no_repr(md)
    no_repr(" ".join(parse(out / "report.html").text))
    # the tables are stationary, peaks as 3 sigma; the plots are one record, and say so
    assert "Statistic: stationary" in md and "peaks are 3 sigma" in md
    assert "nominal (stationary)" in md and "one record of the scenario" in md
    rows = cells(md, "Load cases")
    assert [r[0] for r in rows] == [c["name"] for c in doc["scenarios"]]
    for r, case in zip(rows, doc["scenarios"]):
        binds = [c["name"] for c in case["constraints"] if c["optimal"] >= c["limit"] * (1 - 1e-3)]
        assert r[-2] == (", ".join(binds) or "none"), r
        assert (r[-1] == "worst") == (case["name"] == doc["worst_case"])
        assert r[3] == f"{case['objective']['optimal']:.4g}"
    assert sum(r[-1] == "worst" for r in rows) == 1
    # the long simulation's check is a table, not a dict
    assert "| optimal | seat_wrms |" in md


def test_numbers_in_a_report_never_show_minus_zero():
    from qcar.optimizer.runreport import num, pct, signed_pct

    assert num(-1e-20) == "-1e-20" and num(-0.0) == "0" and num(-0.00004) == "-4e-05"
    assert pct(0.41285, 0.41302) == "-0.04%" and pct(1.0, 1.0) == "0%" and pct(1 - 1e-12, 1.0) == "0%"
    assert signed_pct(-0.0004) == "-0.0004%" and signed_pct(12.345, 1) == "+12.3%"
    assert num(24000.0) == "24000" and num(0.0062683) == "0.006268" and num(625.1877) == "625.2"


def test_pareto_report(tmp_path, cli):
    out = tmp_path / "p"
    code, so, err = cli("pareto", "--tradeoff", "seat_defl", "--points", "2", "--quiet",
                        "--duration", "1", "--lead-in", "1", "--out", out)
    assert code in (0, 1), err
    wrote = so.strip().splitlines()[-1]
    assert "wrote" in wrote and "report.html" in wrote and "report.md" in wrote
    p = parse(out / "report.html")
    no_external(p)
    check_figures(p, out)
    text = " ".join(p.text)
    no_repr(text)
    no_repr((out / "report.md").read_text())
    assert "Front against nominal" in text and "Limits held" in text and "Warnings" in text


def test_study_report(tmp_path, cli):
    out = tmp_path / "s"
    code, _, err = cli("study", "studies/road_classes.toml", "--out", out, "--quiet")
    assert code == 0, err
    p = parse(out / "report.html")
    no_external(p)
    check_figures(p, out)
    text = " ".join(p.text)
    no_repr(text)
    no_repr((out / "report.md").read_text())
    assert "tyre lift off" in text  # class E, from the warnings counts
    assert "Summary" in text


@pytest.mark.parametrize("bad", ['<img src="http://x/y.png">', '<link href="https://cdn/x.css">'])
def test_the_external_resource_check_can_fail(tmp_path, bad):
    f = tmp_path / "r.html"
    f.write_text(f"<html><body>{bad}</body></html>")
    with pytest.raises(AssertionError):
        no_external(parse(f))


def test_optimize_shows_progress_unless_quiet(tmp_path, cli, monkeypatch):
    """One updating line on a terminal's stderr: iteration, objective (1 = nominal) and
    infeasibility. (The local SLSQP solve from nominal: --global off.)"""
    import sys

    monkeypatch.setattr(sys.stderr, "isatty", lambda: True, raising=False)
    short = ("--duration", "1", "--lead-in", "0.5")
    code, _, err = cli("optimize", "--method", "shooting", "--global", "off", *short, "--out", tmp_path / "a")
    assert code == 0
    updates = [u for u in err.replace("\r", "\n").splitlines() if "iteration" in u]
    assert updates and "objective" in updates[-1] and "infeasibility" in updates[-1]
    doc = json.loads((tmp_path / "a" / "optimum.json").read_text())
    last = updates[-1]
    assert f"iteration {doc['solver']['iterations']}" in last
    # the objective shown is relative to nominal: the optimum's ratio, independently from the JSON
    ratio = doc["objective"]["optimal"] / doc["objective"]["nominal"]
    shown = float(last.split("objective ")[1].split(",")[0])
    assert shown == pytest.approx(ratio, rel=1e-4)
    code, _, err = cli("optimize", "--method", "shooting", "--global", "off", "--quiet", *short,
                       "--out", tmp_path / "b")
    assert code == 0 and "iteration" not in err


def test_console_lines_a_reader_trips_over(tmp_path, cli):
    """qcar model shows the bounds qcar optimize uses (b2 = 0: [0, 2x nominal], README), an
    undamped mode's damping ratio as 0, not -0; qcar comfort names the weighting as ISO does."""
    code, out, _ = cli("model", "--set", "b2=0")
    assert code == 0
    b2 = next(ln for ln in out.splitlines() if ln.split()[:1] == ["b2"])
    assert "0:3100" in b2.split() and "775:3100" not in out
    code, out, _ = cli("model", "--set", "b1=1000")
    assert "500:2000" in next(ln for ln in out.splitlines() if ln.split()[:1] == ["b1"]).split()
    code, out, _ = cli("model", "--model", "qc2", "--set", "b2=0")
    assert code == 0 and "zeta" in out and "-0.0000" not in out
    import numpy as np

    t = np.arange(0.0, 2.0005, 0.001)
    f = tmp_path / "acc.csv"
    f.write_text("t,acc\n" + "".join(f"{a:.6f},{0.5 * np.sin(8 * np.pi * a):.9f}\n" for a in t))
    code, out, _ = cli("comfort", f)
    assert code == 0 and "weighting Wk" in out and "WK" not in out
    code, out, _ = cli("comfort", f, "--weighting", "wd")
    assert "weighting Wd" in out


def test_console_changes_never_show_minus_zero():
    """The before/after table and the validation line: a small decrease is -0.04%, not -0.0%."""
    from qcar.optimizer.validation import summary_line
    from qcar.optimizer.writers import improvement_table

    doc = {"status": "optimal",
           "objective": {"name": "wrms", "nominal": 1.0, "optimal": 0.9, "unit": "m/s^2"},
           "parameters": {"b1": 850.0}, "nominal_parameters": {"b1": 850.0}, "parameters_at_bound": {},
           "constraints": [{"name": "tire_load", "limit": 0.413, "nominal": 0.41302, "optimal": 0.41285,
                            "unit": "-", "active": True, "ok": True}]}
    text = improvement_table(doc)
    assert "-0.0%" not in text and "+0.0%" not in text
    assert "-0.04%" in text and "-10.0%" in text  # 0.41285 / 0.41302 - 1 = -0.041%
    line = summary_line({"seeds": [2, 3], "improvement_pct": {"mean": 1.2, "min": -0.029, "max": 2.0},
                         "training_improvement_pct": 2.3, "seeds_exceeding_limit_nominal_met": 0,
                         "seeds_raising_a_constraint": 0})
    assert "min -0.03%" in line and "-0.0%" not in line
