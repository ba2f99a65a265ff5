"""Figure content: limit and lift-off lines, roads against distance, a_w in legends, PSDs
against ISO 8608, transmissibility against the rigid-body limit, no "Seat" for qc2.

The figures are captured just before they are saved (plots.save patched), so the
test reads the drawn data, not pixels."""
import csv
import json
import math

import numpy as np
import pytest
from qcar.models.parameters import G0
from qcar.optimizer import plots


@pytest.fixture
def drawn(monkeypatch):
    """name -> {"lines": [(label, x, y)], "title": str, "ylabel": str} of every saved figure."""
    seen = {}
    real = plots.save

    def capture(fig, path, *a, **k):
        axes = fig.get_axes()
        seen[path.name] = {
            "lines": [(ln.get_label(), np.asarray(ln.get_xdata(), float), np.asarray(ln.get_ydata(), float))
                      for ax in axes for ln in ax.get_lines()],
            "titles": [ax.get_title() for ax in axes],
            "ylabels": [ax.get_ylabel() for ax in axes],
            "xlabels": [ax.get_xlabel() for ax in axes],
            "legend": [t.get_text() for ax in axes if ax.get_legend() for t in ax.get_legend().get_texts()],
            "collections": sum(len(ax.collections) for ax in axes),
        }
        real(fig, path, *a, **k)

    monkeypatch.setattr(plots, "save", capture)
    return seen


def flat_levels(fig):
    """The y values of horizontal lines (axhline: constant y over the axis)."""
    return sorted(float(y[0]) for _, x, y in fig["lines"] if y.size == 2 and y[0] == y[1])


def test_optimize_plots_carry_limits_lift_off_and_aw(tmp_path, cli, drawn):
    out = tmp_path / "o"
    code, _, err = cli("optimize", "--method", "shooting", "--quiet", "--out", out)
    assert code == 0, err
    doc = json.loads((out / "optimum.json").read_text())
    lim = {c["name"]: c["limit"] for c in doc["constraints"]}
    static = (78 + 325 + 45) * G0
    tf = flat_levels(drawn["tire_force.png"])
    # the lift-off line on the unloading side: the road pushes the wheel with W - f
    assert tf == pytest.approx(sorted([-lim["tire_load"] * static, lim["tire_load"] * static, static]))
    lift = [y[0] for label, _, y in drawn["tire_force.png"]["lines"] if label.startswith("lift-off")]
    assert lift == pytest.approx([static])
    sd = flat_levels(drawn["suspension_deflection.png"])
    assert sd == pytest.approx([-lim["susp_defl"] * 1e3, lim["susp_defl"] * 1e3])
    legend = " ".join(drawn["seat_acceleration.png"]["legend"])
    assert f"a_w {doc['objective']['nominal']:.3f}" in legend
    assert f"a_w {doc['objective']['optimal']:.3f}" in legend
    assert legend.count("this record") == 4  # the statistic the figure shows: this record's a_w
    for name in ("seat_acceleration_psd.png", "road_psd.png", "weighted_transmissibility.png"):
        assert name in drawn and (out / name).is_file()


def test_tyre_deflection_lift_off_line_is_on_the_unloading_side(tmp_path, cli, drawn):
    """On the 5 cm bump the tyre deflection x3 - xr reaches the lift-off line +W/kt (the
    tyre force kt (x3 - xr) = +W); its compression side (-1.6 W/kt) carries no line."""
    code, _, _ = cli("simulate", "--road", "bump:h=0.05,l=0.5", "--duration", "2", "--out", tmp_path / "b")
    assert code == 0
    fig = drawn["tire_deflection.png"]
    (level,) = [y[0] for label, _, y in fig["lines"] if label.startswith("lift-off")]
    assert level == pytest.approx((78 + 325 + 45) * G0 / 190000.0 * 1e3)  # mm
    (defl,) = [y for label, _, y in fig["lines"] if label == "tyre"]
    assert defl.max() > level > 0 > defl.min()


def test_road_against_distance_shows_the_bump(tmp_path, cli, drawn):
    code, _, _ = cli("simulate", "--road", "bump:h=0.05,l=0.5", "--out", tmp_path / "b")
    assert code == 0
    fig = drawn["road_profile.png"]
    assert fig["xlabels"] == ["distance x (m)"] and "mm" in fig["ylabels"][0]
    (_, x, y), = fig["lines"]
    assert x.min() < 0 < 0.5 < x.max()
    assert y.max() == pytest.approx(50.0, rel=1e-3)  # the 0.05 m bump, in mm
    assert np.count_nonzero(y > 1.0) > 100  # drawn with many points, not a one-sample spike


def test_step_is_visible(tmp_path, cli, drawn):
    cli("simulate", "--road", "step:h=0.05", "--out", tmp_path / "s")
    (_, x, y), = drawn["road_profile.png"]["lines"]
    assert y[x < 0].max() == 0 and y[x > 0.01].min() == pytest.approx(50.0)


def test_road_psd_lies_in_its_iso8608_class(tmp_path, cli, drawn):
    """A class C road's PSD inside the class band (Gd(n0) = 256e-6 m^3 at n0 = 0.1 /m)."""
    cli("simulate", "--duration", "20", "--out", tmp_path / "r")
    label, n, gd = drawn["road_psd.png"]["lines"][0]
    band = (n > 0.2) & (n < 2.5)
    ratio = gd[band] / (256e-6 * (n[band] / 0.1) ** -2)
    assert 0.5 < float(np.median(ratio)) < 2.0


def test_transmissibility_tends_to_the_rigid_body(tmp_path, cli, drawn):
    """At 0.1 Hz the car follows the road: |a / z| -> (2 pi f)^2."""
    cli("simulate", "--duration", "1", "--out", tmp_path / "t")
    label, f, h = drawn["transmissibility.png"]["lines"][0]
    assert f[0] == pytest.approx(0.1) and h[0] == pytest.approx((2 * math.pi * 0.1) ** 2, rel=0.02)


def test_no_seat_title_for_qc2(tmp_path, cli, drawn):
    cli("simulate", "--model", "qc2", "--duration", "1", "--out", tmp_path / "q")
    for name, fig in drawn.items():
        for text in fig["titles"] + fig["ylabels"]:
            assert "seat" not in text.lower(), (name, text)


def test_pareto_plot_in_mm_with_names_and_held_limits(tmp_path, cli, drawn, monkeypatch):
    texts = []
    from matplotlib.axes import Axes

    real_text = Axes.text

    def keep(self, x, y, s, *a, **k):
        texts.append(s)
        return real_text(self, x, y, s, *a, **k)

    monkeypatch.setattr(Axes, "text", keep)
    code, _, err = cli("pareto", "--tradeoff", "seat_defl", "--points", "2", "--quiet",
                       "--duration", "1", "--lead-in", "1", "--out", tmp_path / "p")
    assert code in (0, 1), err
    doc = json.loads((tmp_path / "p" / "pareto.json").read_text())
    fig = drawn["pareto.png"]
    assert fig["xlabels"] == ["peak seat deflection |x1 − x2| (mm)"]
    assert "seat_defl" not in fig["titles"][0] and "wrms" not in fig["titles"][0]
    box = "\n".join(texts)
    assert "held:" in box
    susp = next(c for c in doc["limits"] if c["name"] == "susp_defl")
    assert f"{susp['limit'] * 1e3:.4g} mm" in box
    (_, xn, _), = [ln for ln in fig["lines"] if ln[0] == "nominal design"]
    assert xn[0] == pytest.approx(doc["nominal"]["tradeoff_value"] * 1e3)


def test_study_plots_name_quantities_mark_nominal_and_overlay_the_paper(tmp_path, cli, drawn, monkeypatch):
    from qcar.optimizer.study import report

    seen = {}
    real = report._save

    def capture(fig, p):
        seen[p.name if hasattr(p, "name") else str(p)] = [
            (ax.get_ylabel(), [(ln.get_label(), list(ln.get_xdata()), list(ln.get_ydata()))
                               for ln in ax.get_lines()]) for ax in fig.get_axes() if ax.get_visible()]
        real(fig, p)

    monkeypatch.setattr(report, "_save", capture)
    code, _, err = cli("study", "studies/paper_variation.toml", "--out", tmp_path / "pv", "--quiet")
    assert code == 0, err
    (panels,) = [v for k, v in seen.items() if "plot_b2" in k]
    ylabels = [y for y, _ in panels]
    assert "r.m.s. seat acceleration (m/s^2)" in ylabels and "seat_acc_rms" not in " ".join(ylabels)
    for _, lines in panels:
        assert any(lab == "nominal" and x[0] == 1550.0 for lab, x, _ in lines)
    rms = dict(panels)["r.m.s. seat acceleration (m/s^2)"]
    (paper,) = [ln for ln in rms if ln[0].startswith("paper")]
    assert paper[1] == [1300.0, 1550.0, 1800.0] and paper[2] == [0.6005, 0.6573, 0.7183]  # Table 2 as printed


def outside(fig):
    """The axis, tick and title texts of ``fig`` that reach outside the image (drawn, in pixels)."""
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    w, h = fig.bbox.width, fig.bbox.height
    bad = []
    for ax in fig.get_axes():
        if not ax.get_visible():
            continue
        texts = [ax.xaxis.label, ax.yaxis.label, ax.title]
        for axis, (lo, hi) in ((ax.xaxis, ax.get_xlim()), (ax.yaxis, ax.get_ylim())):
            lo, hi = min(lo, hi), max(lo, hi)
            tol = 1e-9 * (hi - lo)
            texts += [t.label1 for t in axis.get_major_ticks() if lo - tol <= t.get_loc() <= hi + tol]
        for t in texts:
            if t.get_visible() and t.get_text():
                b = t.get_window_extent(r)
                if b.x0 < -0.5 or b.y0 < -0.5 or b.x1 > w + 0.5 or b.y1 > h + 0.5:
                    bad.append(t.get_text())
    return bad


def test_categorical_study_ticks_stay_inside_the_figure(tmp_path, cli, monkeypatch):
    """The last road class's tick label (iso8608:E, a case without a value: infeasible) was cut at
    the right edge; the panels say why it has no point."""
    from qcar.optimizer.study import report

    clipped = {}
    real = report._save

    def check(fig, p):
        clipped[p.name] = outside(fig)
        real(fig, p)

    monkeypatch.setattr(report, "_save", check)
    f = tmp_path / "s.toml"
    f.write_text('name = "r"\nkind = "optimize"\n[scenario]\nduration_s = 1.0\nlead_in_s = 0.5\n'
                 '[[vary]]\nname = "road"\nvalues = ["iso8608:A", "iso8608:B", "iso8608:E"]\n'
                 '[optimize]\nstatistic = "stationary"\n'
                 '[optimize.limits]\nsusp_defl = 0.04\nseat_defl = 0.03\ntire_load = 0.8\n')
    texts = []
    from matplotlib.axes import Axes

    real_text = Axes.text
    monkeypatch.setattr(Axes, "text", lambda self, x, y, s, *a, **k: texts.append((x, s))
                        or real_text(self, x, y, s, *a, **k))
    code, _, err = cli("study", f, "--out", tmp_path / "o", "--quiet", "--jobs", "1")
    assert code == 0, err
    rows = list(csv.DictReader(open(tmp_path / "o" / "cases.csv")))
    assert [r["status"] for r in rows] == ["optimal", "optimal", "infeasible"]  # the premise
    assert len(clipped) == 1 and list(clipped.values()) == [[]], clipped
    assert texts and all(t == (2, "infeasible") for t in texts)  # every panel, at E's place


def test_simulation_plot_saves_with_its_labels_inside():
    import qcar

    sim = qcar.simulate(duration_s=0.5, lead_in_s=0.1)
    fig = sim.plot()
    fig.savefig(__import__("io").BytesIO(), format="png")  # what a user does: savefig, no layout call
    assert fig.get_axes()[0].get_ylabel() and outside(fig) == []
