"""qcar pareto: the front is monotone, not beaten by random designs, ends at qcar optimize's
optimum; CSV columns as contracted; bad input; infeasible points; the pareto study kind.

A short scenario (1 s after a 1 s lead-in) at the default collocation grid keeps each front to
a few seconds while every point still passes the exact re-simulation check (0.1 %).
"""
import csv
import io
import json
from pathlib import Path

import numpy as np
import pytest
from conftest import qcar

ROOT = Path(__file__).resolve().parents[3]
SHORT = ("--duration", "1", "--lead-in", "1")

#: The contract of issue 5, to the letter (metrics in between).
HEAD = ["point", "tradeoff_limit", "objective", "seat_wrms", "suspension_defl_max",
        "seat_suspension_defl_max", "tire_load_ratio_max"]
TAIL = ["b1", "b2", "k1", "k2", "status", "dominated"]


def rows_of(path):
    return list(csv.DictReader(io.StringIO(Path(path).read_text())))


@pytest.fixture(scope="module", params=["shooting", "collocation"])
def front(tmp_path_factory, request):
    """The same 5-point front by both methods (shooting is the default): every contract
    test below holds for each."""
    out = tmp_path_factory.mktemp("pareto") / "front"
    r = qcar("pareto", "--tradeoff", "susp_defl", "--points", "5", *SHORT, "--quiet", "--jobs", "2",
             "--method", request.param, "--out", str(out))
    assert r.returncode == 0, r.stderr
    doc = json.loads((out / "pareto.json").read_text())
    return out, rows_of(out / "pareto.csv"), doc


def test_files_and_csv_columns_as_contracted(front):
    out, rows, doc = front
    assert sorted(p.name for p in out.iterdir()) == ["pareto.csv", "pareto.json", "pareto.png",
                                                     "report.html", "report.md"]
    header = (out / "pareto.csv").read_text().splitlines()[0].split(",")
    assert header[:len(HEAD)] == HEAD
    assert header[-len(TAIL):] == TAIL
    from qcar.optimizer.study.cases import METRIC_COLUMNS

    middle = header[len(HEAD):-len(TAIL)]
    assert set(METRIC_COLUMNS) <= set(middle) | set(HEAD)  # every re-simulated metric
    assert len(rows) == 5 and [int(r["point"]) for r in rows] == list(range(5))
    for key in ("scenario", "bounds", "limits", "solver", "versions", "tradeoff", "nominal"):
        assert key in doc
    starts = [p["start"] for p in doc["solver"]["points"]]
    if doc["solver"]["method"] == "collocation":
        assert doc["solver"]["nlp_builds"] == 1
        # how each solve started (a point the seeding replaced says so after a comma)
        assert [s.split(",")[0] for s in starts[:-1]] == ["epigraph"] + ["warm"] * 3
        assert all(s.split(", ")[1:] in ([], ["seeded: SLSQP from a cloud design"],
                                         ["seeded: SLSQP from a given design"]) or "kept point" in s
                   for s in starts[:-1]), starts
    else:
        assert doc["solver"]["method"] == "shooting" and "ipopt_options" not in doc["solver"]
        assert doc["solver"]["screened"] == 256 and doc["solver"]["constraints_per_solve"] > 1000
        assert all(s.startswith("SLSQP from ") for s in starts[:-1]), starts
        assert all(p["backoff_rounds"] == 0 for p in doc["front"])
    # the loose end: the relaxed solve from the global phase's best candidate
    assert starts[-1].startswith("relaxed, global candidate"), starts[-1]
    g = doc["solver"]["global"]
    assert g["starts"] >= 1 and g["candidates"] and "wall_s" not in g  # same bytes for same inputs
    assert (out / "pareto.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_every_point_verified_and_objective_never_rises_as_limit_loosens(front):
    _, rows, doc = front
    assert all(r["status"] == "optimal" for r in rows), [r["status"] for r in rows]
    lim = [float(r["tradeoff_limit"]) for r in rows]
    obj = [float(r["objective"]) for r in rows]
    assert lim == sorted(lim) and lim[0] < lim[-1]
    for a, b in zip(obj, obj[1:]):
        assert b <= a * (1 + 1e-3), obj
    # re-simulated trade-off measure within 0.1 % of each point's limit (the status rule), and
    # each limit's margin column is 1 - value / limit; the objective column is wrms
    lims = {x["name"]: x["limit"] for x in doc["limits"]}
    for r in rows:
        assert float(r["suspension_defl_max"]) <= float(r["tradeoff_limit"]) * 1.001
        assert float(r["susp_defl_margin"]) == pytest.approx(
            1 - float(r["suspension_defl_max"]) / float(r["tradeoff_limit"]), abs=1e-7)
        assert float(r["tire_load_margin"]) == pytest.approx(
            1 - float(r["tire_load_ratio_max"]) / lims["tire_load"], abs=1e-7)
        assert float(r["seat_defl_margin"]) >= -1e-3
        assert float(r["objective"]) == pytest.approx(float(r["seat_wrms"]), rel=1e-6)
    # all non-dominated, and a real trade-off: the tight end costs comfort
    assert all(r["dominated"] == "false" for r in rows)
    assert obj[0] > 1.2 * obj[-1]
    t = doc["tradeoff"]
    assert t["range_source"] == "auto" and t["range"][0] == pytest.approx(
        t["tightest_feasible"] * (1 + t["tight_margin"]))


def test_no_random_design_dominates_the_front(front):
    """Issue 13: 2,000 designs drawn within the bounds (log-uniform), exact simulator, meeting
    the other limits: none dominates a point by more than 0.1 % (at least as good in both,
    more than 0.1 % better in one), and none is tighter than the front's tight end."""
    from qcar.models.metrics import evaluate
    from qcar.models.scenario import Scenario
    from qcar.models.vehicle import get_model

    _, rows, doc = front
    model = get_model("seat3")
    rng = np.random.default_rng(12345)
    n = 2000
    params = {}
    for name, (lo, hi) in doc["bounds"].items():
        params[name] = lo * (hi / lo) ** rng.random(n)  # log-uniform over the bounds
    m = evaluate(model, params, Scenario(**doc["scenario"]), stationary=False)
    lim = {c["name"]: c["limit"] for c in doc["limits"]}
    ok = (m["seat_suspension_defl_max"] <= lim["seat_defl"]) & (m["tire_load_ratio_max"] <= lim["tire_load"])
    assert ok.sum() >= 50, "too few random designs meet the other limits for a meaningful check"
    x, y = m["suspension_defl_max"][ok], m["seat_wrms"][ok]
    for r in rows:
        fx, fy = float(r["suspension_defl_max"]), float(r["objective"])
        beats = (x <= fx) & (y <= fy) & ((x < fx * (1 - 1e-3)) | (y < fy * (1 - 1e-3)))
        assert not beats.any(), (r["point"], x[beats][:3], y[beats][:3])
    assert x.min() >= doc["tradeoff"]["tightest_feasible"] * (1 - 1e-3)


def test_no_local_optimum_from_random_designs_beats_a_point_by_more_than_0p1pct(front):
    """Issue 13: for every point, SLSQP on the exact simulator (an independent local
    solver) under that point's own limits, started from the best of 300 random designs
    that meet them, does not find a design more than 0.1 % better."""
    from conftest import problem_of
    from qcar.models.metrics import evaluate
    from qcar.models.scenario import Scenario
    from qcar.models.vehicle import get_model
    from qcar.optimizer.shooting import Shooting

    _, rows, doc = front
    sc = Scenario(**doc["scenario"])
    rng = np.random.default_rng(2026)
    n = 300
    params = {name: lo * (hi / lo) ** rng.random(n) for name, (lo, hi) in doc["bounds"].items()}
    m = evaluate(get_model("seat3"), params, sc, stationary=False)
    lim = {c["name"]: c["limit"] for c in doc["limits"]}
    ok = (m["seat_suspension_defl_max"] <= lim["seat_defl"]) & (m["tire_load_ratio_max"] <= lim["tire_load"])
    checked = 0
    for r in rows:
        cap = float(r["tradeoff_limit"])
        sel = ok & (m["suspension_defl_max"] <= cap)
        if not sel.any():
            continue  # the tight end: no random design is that stiff in rattle space
        i = int(np.argmin(np.where(sel, m["seat_wrms"], np.inf)))
        prob = problem_of(scenario=sc, limits={**lim, "susp_defl": cap})
        s = Shooting(prob).solve(start={k: float(v[i]) for k, v in params.items()})
        assert s.success, s.status
        assert float(r["objective"]) <= s.objective * (1 + 1e-3), (r["point"], r["objective"], s.objective)
        checked += 1
    assert checked >= 3


def test_loosest_point_matches_one_optimize_with_that_limit(front):
    from conftest import problem_of
    from qcar.models.scenario import Scenario
    from qcar.optimizer.collocation import Grid
    from qcar.optimizer.driver import optimize

    _, rows, doc = front
    last = rows[-1]
    prob = problem_of(model="seat3", scenario=Scenario(**doc["scenario"]), objective="wrms",
                      limits={"susp_defl": float(last["tradeoff_limit"])})
    grid = doc["solver"].get("grid") or {"intervals_per_s": Grid.intervals_per_s, "degree": Grid.degree}
    res = optimize(prob, grid=Grid(**{k: grid[k] for k in ("intervals_per_s", "degree")}))
    assert res.ok, res.message
    assert float(last["objective"]) == pytest.approx(res.objective_resim, rel=1e-3)
    for n in ("b1", "b2", "k1", "k2"):
        assert float(last[n]) == pytest.approx(res.values[n], rel=2e-2)


@pytest.mark.parametrize("args,needle", [
    (["--tradeoff", "rattle"], "unknown trade-off 'rattle'"),
    (["--tradeoff", "susp_defl", "--points", "1"], "--points must be >= 2"),
    (["--tradeoff", "susp_defl", "--range", "0.02:0.01"], "LO must be < HI"),
    (["--tradeoff", "susp_defl", "--range", "0.02:0.02"], "LO must be < HI"),
    (["--tradeoff", "susp_defl", "--range", "abc"], "--range must be LO:HI"),
    (["--points", "5"], "--tradeoff is required"),
    (["--tradeoff", "susp_defl", "--limit", "susp_defl=0.01"], "whose limit is swept"),
    (["--tradeoff", "seat_defl", "--model", "qc2"], "does not apply to the qc2 model"),
    (["--tradeoff", "susp_defl", "--jobs", "0"], "--jobs must be >= 1"),
])
def test_bad_input_exit_2_one_line_nothing_written(tmp_path, args, needle):
    out = tmp_path / "out"
    r = qcar("pareto", *args, "--out", str(out), cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], r.stderr
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("front", ["shooting", pytest.param("collocation", marks=pytest.mark.slow)],
                         indirect=True)
def test_same_inputs_same_files_in_one_process_or_two(front, tmp_path):
    """The fixture ran the solves in two processes (collocation: its two chains; shooting:
    half the polishes each, in lockstep); --jobs 1 runs them in one. The default run checks
    the default method (7 s); collocation's second front (26 s under load) is slow."""
    out0, _, doc = front
    out = tmp_path / "again"
    r = qcar("pareto", "--tradeoff", "susp_defl", "--points", "5", *SHORT, "--quiet", "--jobs", "1",
             "--method", doc["solver"]["method"], "--out", str(out))
    assert r.returncode == 0, r.stderr
    for name in ("pareto.csv", "pareto.json", "pareto.png", "report.html", "report.md"):
        assert (out / name).read_bytes() == (out0 / name).read_bytes(), name


def test_pareto_study_with_an_infeasible_point(tmp_path):
    """kind = "pareto" from TOML; a limit below the tightest feasible one is an infeasible row."""
    f = tmp_path / "p.toml"
    f.write_text('name = "p"\nkind = "pareto"\n[scenario]\nduration_s = 1.0\nlead_in_s = 1.0\n'
                 '[pareto]\ntradeoff = "susp_defl"\npoints = 2\nrange = [0.002, 0.015]\n')
    out = tmp_path / "res"
    r = qcar("study", str(f), "--out", str(out), "--quiet")
    assert r.returncode == 0, r.stderr  # the run continues past the infeasible point
    rows = rows_of(out / "pareto.csv")
    assert [r["status"] for r in rows] == ["infeasible", "optimal"]
    assert rows[0]["dominated"] == "" and rows[1]["dominated"] == "false"
    doc = json.loads((out / "study.json").read_text())
    assert doc["study"]["kind"] == "pareto" and doc["study"]["pareto"]["range"] == [0.002, 0.015]
    assert json.loads((out / "pareto.json").read_text())["counts"]["infeasible"] == 1


def test_shipped_pareto_studies_load():
    from qcar.optimizer.study import load_study

    for name, tradeoff in (("pareto_comfort_vs_travel", "susp_defl"),
                           ("pareto_comfort_vs_road_holding", "tire_load")):
        s = load_study(ROOT / "studies" / f"{name}.toml")
        assert s.kind == "pareto" and s.pareto["tradeoff"] == tradeoff and s.pareto["points"] == 15


@pytest.mark.parametrize("text,needle", [
    ('kind = "pareto"\n', "needs a [pareto] table"),
    ('kind = "pareto"\n[pareto]\ntradeoff = "rattle"\n', "unknown trade-off"),
    ('kind = "pareto"\n[pareto]\ntradeoff = "susp_defl"\npoints = 1\n', "--points must be >= 2"),
    ('kind = "pareto"\n[pareto]\ntradeoff = "susp_defl"\nrange = [0.02, 0.01]\n', "LO must be < HI"),
    ('kind = "pareto"\n[pareto]\ntradeof = "susp_defl"\n', "did you mean 'tradeoff'"),
    ('kind = "pareto"\n[pareto]\ntradeoff = "susp_defl"\nmethod = "bogus"\n',
     "unknown front method 'bogus'"),
    ('kind = "pareto"\n[pareto]\ntradeoff = "susp_defl"\nmethod = "shooting"\nintervals_per_s = 100\n',
     "set the collocation grid"),
])
def test_bad_pareto_study_exit_2(tmp_path, text, needle):
    f = tmp_path / "p.toml"
    f.write_text(text)
    r = qcar("study", str(f), "--out", str(tmp_path / "res"))
    assert r.returncode == 2 and needle in r.stderr, r.stderr
    assert not (tmp_path / "res").exists()


def test_config_file_pareto_table_and_command_line_override(tmp_path):
    """--config FILE.toml with a [pareto] table; --points on the command line wins."""
    f = tmp_path / "c.toml"
    f.write_text('objective = "wrms"\ndesign = ["b2", "k2"]\n[scenario]\nduration_s = 1.0\n'
                 'lead_in_s = 1.0\n[pareto]\ntradeoff = "susp_defl"\npoints = 7\n'
                 'range = [0.0125, 0.02]\n')
    out = tmp_path / "out"
    r = qcar("pareto", "--config", str(f), "--points", "2", "--quiet", "--out", str(out))
    assert r.returncode == 0, r.stderr
    doc = json.loads((out / "pareto.json").read_text())
    assert doc["points"] == 2 and doc["design"] == ["b2", "k2"]
    assert doc["tradeoff"]["range"] == [0.0125, 0.02] and doc["tradeoff"]["range_source"] == "user"
    assert doc["scenario"]["duration_s"] == 1.0
    rows = rows_of(out / "pareto.csv")
    assert [float(r["tradeoff_limit"]) for r in rows] == [0.0125, 0.02]
    # b1 and k1 are not design variables: the CSV holds their nominal values
    assert {float(r["b1"]) for r in rows} == {850.0} and {float(r["k1"]) for r in rows} == {8550.0}


def test_a_front_without_a_verified_point_exits_1_and_says_so(tmp_path):
    """Tyre-load limits far below anything reachable: every point infeasible, nothing optimal."""
    out = tmp_path / "out"
    r = qcar("pareto", "--tradeoff", "tire_load", "--range", "0.01:0.02", "--points", "2", *SHORT,
             "--design", "b2,k2", "--quiet", "--out", str(out))
    assert r.returncode == 1, r.stderr
    assert "2 of 2 points not verified" in r.stderr
    doc = json.loads((out / "pareto.json").read_text())
    assert doc["status"] == "infeasible" and doc["counts"]["optimal"] == 0
    assert doc["counts"]["non_dominated"] == 0
    assert [row["status"] for row in rows_of(out / "pareto.csv")] == ["infeasible", "infeasible"]


@pytest.mark.parametrize("args,tradeoff,column", [
    (["--tradeoff", "tire_load_rms"], "tire_load_rms", "tire_load_rms_ratio"),
    (["--tradeoff", "seat_defl"], "seat_defl", "seat_suspension_defl_max"),
    (["--model", "qc2", "--tradeoff", "tire_load"], "tire_load", "tire_load_ratio_max"),
])
def test_other_tradeoffs_and_qc2(tmp_path, args, tradeoff, column):
    """An r.m.s. trade-off (an integral constraint, not a path one), the seat, and the 2-DOF car."""
    out = tmp_path / "out"
    r = qcar("pareto", *args, "--points", "3", *SHORT, "--quiet", "--out", str(out))  # ends and a middle
    assert r.returncode == 0, r.stderr
    rows = rows_of(out / "pareto.csv")
    doc = json.loads((out / "pareto.json").read_text())
    assert doc["tradeoff"]["name"] == tradeoff and doc["status"] == "complete"
    obj = [float(x["objective"]) for x in rows]
    assert all(b <= a * (1 + 1e-3) for a, b in zip(obj, obj[1:])), obj
    assert obj[0] > obj[-1] * 1.01  # the limit binds: a real trade-off
    for x in rows:  # the re-simulated measure holds each point's own limit (0.1 % tolerance)
        assert float(x[column]) <= float(x["tradeoff_limit"]) * 1.001
    if "qc2" in args:
        # the 2-DOF car has no seat: no b1 or k1, and b2, k2 are its design variables
        assert doc["model"] == "qc2" and doc["design"] == ["b2", "k2"]
        assert all(x["b1"] == "" and x["k1"] == "" and float(x["b2"]) > 0 for x in rows)


@pytest.mark.parametrize("flag,needle", [(["--scheduler", "tcp://127.0.0.1:1"], "--scheduler does not apply"),
                                         (["--resume"], "no cases to resume")])
def test_pareto_study_refuses_scheduler_and_resume(tmp_path, flag, needle):
    r = qcar("study", str(ROOT / "studies" / "pareto_comfort_vs_travel.toml"), "--out",
             str(tmp_path / "res"), *flag)
    assert r.returncode == 2 and needle in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not (tmp_path / "res").exists()
