"""The reports in a real browser (Chromium, headless, through playwright): what a reader needs.

At 1,280 and 420 px: no console error, nothing fetched beyond the file itself and
its data: URIs, every image decoded, no horizontal overflow of the page (a wide
table scrolls inside its own box), no Python repr in the text. Not pixels.

Debian's ``chromium`` package provides the browser (``.ci/run`` installs it when it
is missing); without it these tests skip and say why.
"""
from pathlib import Path

import pytest
from conftest import qcar

CHROMIUM = Path("/usr/bin/chromium")
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]
ROOT = Path(__file__).resolve().parents[2]
WIDTHS = (1280, 420)

pytestmark = pytest.mark.skipif(not CHROMIUM.is_file(),
                                reason=f"no browser at {CHROMIUM} (apt-get install chromium; .ci/run does)")


def made(*args):
    """Run qcar for its report, which an infeasible run (exit 1) writes too."""
    r = qcar(*args, cwd=ROOT)
    assert r.returncode in (0, 1), r.stderr
    return r


@pytest.fixture(scope="module")
def browser():
    sync = pytest.importorskip("playwright.sync_api", reason="the playwright package (pip install '.[test]')")
    with sync.sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), args=ARGS)
        yield b
        b.close()


@pytest.fixture(scope="module")
def reports(tmp_path_factory):
    """Small runs of every report kind: optimize (with its validation table), a front, the
    paper's variation study and an optimize study with an infeasible case."""
    tmp = tmp_path_factory.mktemp("reports")
    made("optimize", "--method", "shooting", "--duration", "1", "--lead-in", "0.5", "--quiet",
         "--out", tmp / "optimize")
    made("pareto", "--tradeoff", "seat_defl", "--points", "2", "--statistic", "stationary", "--quiet",
         "--out", tmp / "pareto")
    made("study", ROOT / "studies" / "paper_variation.toml", "--quiet", "--out", tmp / "paper")
    study = tmp / "classes.toml"
    study.write_text('name = "classes"\nkind = "optimize"\n[[vary]]\nname = "road"\n'
                     'values = ["iso8608:A", "iso8608:E"]\n[optimize]\nstatistic = "stationary"\n'
                     '[optimize.limits]\nsusp_defl = 0.04\nseat_defl = 0.03\ntire_load = 0.8\n')
    made("study", study, "--quiet", "--jobs", "1", "--out", tmp / "classes")
    return {d.name: d / "report.html" for d in sorted(tmp.iterdir()) if (d / "report.html").is_file()}


def look(browser, path: Path, width: int) -> dict:
    """Open ``path`` at ``width`` px and return what the checks need."""
    page = browser.new_page(viewport={"width": width, "height": 900})
    errors, requests = [], []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on("request", lambda r: requests.append(r.url))
    try:
        page.goto(path.as_uri(), wait_until="load")
        seen = page.evaluate("""() => ({
            scroll: document.documentElement.scrollWidth,
            images: [...document.images].map(i => [i.complete, i.naturalWidth]),
            text: document.body.innerText,
            tables: [...document.querySelectorAll('table')].map(t => {
                const box = t.parentElement, s = getComputedStyle(box);
                return [s.overflowX, box.getBoundingClientRect().right];
            }),
        })""")
        if width == WIDTHS[0]:
            page.screenshot(path=str(path.with_name(f"screenshot-{width}.png")), full_page=True)
    finally:
        page.close()
    seen["errors"] = errors
    seen["external"] = [u for u in requests if not u.startswith(("file:", "data:"))]
    return seen


def test_every_report_kind_was_written(reports):
    assert set(reports) == {"optimize", "pareto", "paper", "classes"}


@pytest.mark.parametrize("width", WIDTHS)
@pytest.mark.parametrize("kind", ["optimize", "pareto", "paper", "classes"])
def test_report_reads_in_a_browser(browser, reports, kind, width):
    seen = look(browser, reports[kind], width)
    assert seen["errors"] == []
    assert seen["external"] == []
    assert seen["images"] and all(done and w > 0 for done, w in seen["images"]), seen["images"]
    assert seen["scroll"] <= width, f"the page is {seen['scroll']} px wide in a {width} px window"
    for overflow, right in seen["tables"]:  # each table in its own scrolling box inside the page
        assert overflow == "auto" and right <= width + 0.5
    assert "{'" not in seen["text"] and "['" not in seen["text"]


def test_the_browser_checks_can_fail(browser, tmp_path):
    """A wide table outside a scroll box overflows the page; an external image is a request."""
    page = tmp_path / "bad.html"
    wide = "".join(f"<td>{10 ** 9 + i}</td>" for i in range(40))
    page.write_text(f'<!DOCTYPE html><html><body><table><tr>{wide}</tr></table>'
                    f'<img src="http://127.0.0.1:9/x.png"><p>{{\'a\': 1}}</p></body></html>')
    seen = look(browser, page, 420)
    assert seen["scroll"] > 420
    assert seen["external"] == ["http://127.0.0.1:9/x.png"]
    assert any(w == 0 for _, w in seen["images"])
    assert "{'" in seen["text"]
    assert seen["tables"][0][0] != "auto"
