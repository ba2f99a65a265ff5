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



def test_optimize_report(tmp_path, cli):
    out = tmp_path / "o"
    code, _, err = cli("optimize", "--method", "shooting", "--quiet", "--duration", "1", "--lead-in", "0.5",
                       "--out", out)
    assert code == 0, err
    p = parse(out / "report.html")
    no_external(p)
    check_figures(p, out)
    doc = json.loads((out / "optimum.json").read_text())
    text = " ".join(p.text)
    for needle in ("Scenario", "Nominal against optimal", "Limits and margins", "Parameters at a bound",
                   "Warnings", "m/s^2", "N s/m", f"{doc['objective']['nominal']:.5g}",
                   f"{doc['objective']['optimal']:.5g}"):
        assert needle in text, needle
    change = 100 * (doc["objective"]["optimal"] / doc["objective"]["nominal"] - 1)
    assert f"{change:+.2f}%" in text
    for c in doc["constraints"]:  # margins computed here from the JSON
        assert f"{100 * (1 - c['optimal'] / c['limit']):+.2f}%" in text, c["name"]
    md = (out / "report.md").read_text()
    assert "| objective wrms |" in md and f"{change:+.2f}%" in md


def test_pareto_report(tmp_path, cli):
    out = tmp_path / "p"
    code, _, err = cli("pareto", "--tradeoff", "seat_defl", "--points", "2", "--quiet",
                        "--duration", "1", "--lead-in", "1", "--out", out)
    assert code in (0, 1), err
    p = parse(out / "report.html")
    no_external(p)
    check_figures(p, out)
    text = " ".join(p.text)
    assert "Front against nominal" in text and "Limits held" in text and "Warnings" in text


def test_study_report(tmp_path, cli):
    out = tmp_path / "s"
    code, _, err = cli("study", "studies/road_classes.toml", "--out", out, "--quiet")
    assert code == 0, err
    p = parse(out / "report.html")
    no_external(p)
    check_figures(p, out)
    text = " ".join(p.text)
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
