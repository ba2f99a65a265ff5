"""qcar optimize: the default problem end to end, shooting cross-check, contracts, errors.

Expected values come from the problem statement (the paper's nominal design,
the 0.5x-2x default bounds, the contract keys) or are recomputed here from
the written files (CSV time series), never copied from the code's output.
"""
import csv
import io
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import qcar, run_cli
from qcar.models.parameters import G0

PAPER = {"b1": 850.0, "b2": 1550.0, "k1": 8550.0, "k2": 24000.0}
# A short scenario and a coarser grid where the check does not need the full default problem.
SHORT = ["--duration", "1", "--lead-in", "0.5", "--grid-rate", "100"]
# The status rule: an optimum holds every limit within 0.1 % on exact re-simulation.
PEAK_TOL = 0.001


def read_csv(path):
    rows = list(csv.reader(io.StringIO(Path(path).read_text())))
    header = rows[0]
    data = np.array(rows[1:], dtype=float)
    return header, {h: data[:, i] for i, h in enumerate(header)}


def trapezoid(y, t):
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)))


def wrms_of(cols, duration):
    t, a = cols["t"], cols["seat_wacc"]
    m = (t >= -1e-12) & (t <= duration + 1e-9)
    return math.sqrt(trapezoid(a[m] ** 2, t[m]) / duration)


def peaks_of(cols, vehicle):
    static = (vehicle["mp"] + vehicle["ms"] + vehicle["mu"]) * G0
    return {"susp_defl": np.abs(cols["susp_defl"]).max(), "seat_defl": np.abs(cols["seat_defl"]).max(),
            "tire_load": np.abs(cols["tire_force"]).max() / static,
            "lift_off": cols["tire_force"].max() / static}  # one-sided: the unloading side


# --------------------------------------------------------------------------- the default problem

@pytest.fixture(scope="module")
def default_runs(tmp_path_factory):
    """``qcar optimize`` with no options, and ``--method shooting``, run side by side."""
    root = tmp_path_factory.mktemp("default")
    procs = {}
    for method in ("collocation", "shooting"):
        procs[method] = subprocess.Popen(
            [sys.executable, "-m", "qcar", "optimize", "--out", str(root / method)]
            # the reference: SLSQP from the nominal design alone (0.30842, the best known)
            + (["--method", "shooting", "--global", "off"] if method == "shooting" else []),
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    out = {}
    for method, p in procs.items():
        so, se = p.communicate(timeout=600)
        doc_path = root / method / "optimum.json"
        doc = json.loads(doc_path.read_text()) if doc_path.exists() else None
        out[method] = {"rc": p.returncode, "stdout": so, "stderr": se, "dir": root / method, "doc": doc}
    return out


def test_default_optimum_improves_and_meets_every_limit_on_resimulation(default_runs):
    run = default_runs["collocation"]
    assert run["rc"] == 0, run["stderr"]
    doc = run["doc"]
    assert doc["status"] == "optimal"
    dur = doc["scenario"]["duration_s"]
    _, nom = read_csv(run["dir"] / "nominal.csv")
    _, opt = read_csv(run["dir"] / "optimal.csv")
    # objective recomputed from the written time series: sqrt(1/T int a_w^2 dt)
    w_nom, w_opt = wrms_of(nom, dur), wrms_of(opt, dur)
    assert math.isclose(doc["objective"]["nominal"], w_nom, rel_tol=1e-5)
    assert math.isclose(doc["objective"]["optimal"], w_opt, rel_tol=1e-5)
    assert w_opt < w_nom * (1 - 1e-3)
    # every default constraint, recomputed from the optimal time series, within its limit
    p_nom, p_opt = peaks_of(nom, doc["vehicle"]), peaks_of(opt, doc["vehicle"])
    cons = {c["name"]: c for c in doc["constraints"]}
    assert set(cons) == {"susp_defl", "seat_defl", "tire_load", "lift_off"}
    assert cons["lift_off"]["limit"] == 1 / 1.001
    assert cons["lift_off"]["limit_source"] == "lift-off (hard limit)"
    assert p_nom["lift_off"] < p_nom["tire_load"]  # class C: the compression peak is the larger
    for name, c in cons.items():
        if name == "lift_off":  # the hard limit, not the nominal's value
            assert p_opt[name] <= c["limit"] and math.isclose(c["optimal"], p_opt[name], rel_tol=1e-5)
            continue
        # default limit = the exact nominal design's own peak, never raised
        assert math.isclose(c["limit"], p_nom[name], rel_tol=1e-5), name
        # strictly feasible: within 0.1 % of every limit on exact re-simulation
        assert p_opt[name] <= c["limit"] * (1 + 1e-3), (name, p_opt[name], c["limit"])
        assert math.isclose(c["optimal"], p_opt[name], rel_tol=1e-5), name
        assert math.isclose(c["margin"], 1 - p_opt[name] / c["limit"], rel_tol=1e-3, abs_tol=1e-7), name
        assert c["limit_source"] == "nominal"
    # a 1 % gain with every limit at nominal: something must bind
    assert any(c["active"] for c in cons.values())
    for c in cons.values():
        if c["active"]:
            assert c["solver"] >= c["limit"] * (1 - 2e-3), c
    ver = doc["verification"]
    assert ver["constraints_ok"] is True
    # no error on stderr: at most the validation's findings, each a warning line
    assert "before" not in run["stderr"]
    assert all(ln.startswith("qcar optimize: warning: ") for ln in run["stderr"].splitlines()), run["stderr"]
    assert "nominal" in run["stdout"] and "optimal" in run["stdout"]  # the before/after table


def test_default_collocation_matches_resimulation_within_1pct(default_runs):
    doc = default_runs["collocation"]["doc"]
    ver = doc["verification"]
    rel = abs(ver["objective_solver"] - ver["objective_resimulated"]) / ver["objective_resimulated"]
    assert math.isclose(ver["rel_error"], rel, rel_tol=1e-6, abs_tol=1e-12)
    assert rel < 0.01
    for c in doc["constraints"]:
        assert abs(c["solver"] - c["optimal"]) / c["optimal"] < 0.01, c["name"]


def final_point(doc):
    """Re-simulated objective, parameters and constraint values of a run, optimal or not
    (a non-optimal document keeps the solver's last point under ``last_iterate``)."""
    if doc["objective"]["optimal"] is not None:
        return (doc["objective"]["optimal"], doc["parameters"],
                {c["name"]: c["optimal"] for c in doc["constraints"]})
    last = doc["last_iterate"]
    return last["objective"], last["parameters"], last["constraints"]


def test_default_agrees_with_shooting_within_1pct(default_runs):
    col, sh = default_runs["collocation"]["doc"], default_runs["shooting"]["doc"]
    assert sh is not None, default_runs["shooting"]["stderr"]
    assert sh["solver"]["method"] == "shooting"
    assert col["objective"]["nominal"] == pytest.approx(sh["objective"]["nominal"], rel=1e-12)
    f_c, p_c, _ = final_point(col)
    f_s, p_s, c_s = final_point(sh)  # both objectives re-simulated
    assert abs(f_c - f_s) / f_s < 0.01, (f_c, f_s)
    # the global phase and the calibrated collocation polish reach the best known
    # optimum (SLSQP on the exact simulator from nominal), or better
    assert f_c <= f_s * (1 + 1e-6), (f_c, f_s)
    assert f_s < sh["objective"]["nominal"]
    # shooting works on the exact simulator: its design meets the limits outright
    for c in sh["constraints"]:
        assert c_s[c["name"]] <= c["limit"] * (1 + 1e-4), c
    # the two designs are close too (the optimum is not flat to 1 % in every direction)
    for n in PAPER:
        assert abs(p_c[n] / p_s[n] - 1) < 0.1, n


def test_default_shooting_reference_converges(default_runs):
    sh = default_runs["shooting"]
    assert sh["rc"] == 0, sh["stderr"]
    assert sh["doc"]["status"] == "optimal"


def test_optimum_json_contract_and_files(default_runs, tmp_path):
    run = default_runs["collocation"]
    doc, d = run["doc"], run["dir"]
    for key in ("status", "objective", "parameters", "nominal_parameters", "constraints", "verification",
                "solver", "scenario", "bounds"):
        assert key in doc, key
    assert set(doc["objective"]) >= {"name", "nominal", "optimal"}
    assert doc["objective"]["name"] == "wrms"
    assert set(doc["parameters"]) == set(PAPER)
    assert doc["nominal_parameters"] == PAPER
    for c in doc["constraints"]:
        assert set(c) >= {"name", "limit", "nominal", "optimal", "active"}
        assert isinstance(c["active"], bool)
    assert set(doc["verification"]) >= {"objective_resimulated", "rel_error", "constraints_ok"}
    s = doc["solver"]
    assert set(s) >= {"method", "iterations", "nlp_variables"}
    assert not {"wall_s", "build_s", "solve_s"} & set(s)  # wall times are in timings.json only
    assert s["method"] == "collocation"
    assert isinstance(s["iterations"], int) and 0 < s["iterations"] < 500
    tm = json.loads((d / "timings.json").read_text())
    assert 0 < tm["build_s"] < tm["wall_s"] < 600 and 0 < tm["solve_s"] < tm["wall_s"]
    # at least the vehicle states at every collocation point of 0..T (150 intervals/s, degree 3)
    assert s["nlp_variables"] >= 6 * 3 * 150 * doc["scenario"]["duration_s"]
    sc = doc["scenario"]
    assert (sc["road"], sc["speed_kmh"], sc["duration_s"], sc["seed"]) == ("iso8608:C", 40.0, 4.0, 1)
    assert doc["bounds"] == {n: [0.5 * v, 2.0 * v] for n, v in PAPER.items()}
    for n, (lo, hi) in doc["bounds"].items():
        assert lo <= doc["parameters"][n] <= hi
    # nominal.csv and optimal.csv are in qcar simulate's format, on the same road
    sim = tmp_path / "sim"
    r = qcar("simulate", "--out", str(sim))
    assert r.returncode == 0, r.stderr
    h_sim, c_sim = read_csv(sim / "timeseries.csv")
    h_nom, c_nom = read_csv(d / "nominal.csv")
    h_opt, c_opt = read_csv(d / "optimal.csv")
    assert h_nom == h_sim and h_opt == h_sim
    for col in h_sim:
        np.testing.assert_allclose(c_nom[col], c_sim[col], rtol=1e-9, atol=1e-15, err_msg=col)
    np.testing.assert_array_equal(c_opt["t"], c_sim["t"])
    np.testing.assert_array_equal(c_opt["road"], c_sim["road"])
    assert not np.allclose(c_opt["seat_acc"], c_nom["seat_acc"])
    pngs = [p for p in d.iterdir() if p.suffix == ".png"]
    assert len(pngs) >= 3
    for p in pngs:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 5000, p.name


# --------------------------------------------------------------------------- tighter limits

def test_tighter_limits_give_a_worse_or_equal_objective(tmp_path, capsys):
    from qcar.models.scenario import Scenario
    from qcar.optimizer.api import optimize
    from qcar.optimizer.collocation import Grid

    # the default lead-in: with a 0.5 s one, IPOPT stops in a worse local optimum at 0.9x than at 0.8x
    sc = Scenario(duration_s=1.0)
    grid = Grid(intervals_per_s=100)
    base = optimize(scenario=sc, grid=grid)
    assert base["status"] == "optimal", base["message"]
    nominal = {c["name"]: c["nominal"] for c in base["constraints"]}
    results = [(1.0, base)]
    for f in (0.9, 0.8):
        doc = optimize(scenario=sc, grid=grid, limits={"susp_defl": f * nominal["susp_defl"]})
        results.append((f, doc))
    prev = base["objective"]["optimal"]
    for f, doc in results[1:]:
        susp = next(c for c in doc["constraints"] if c["name"] == "susp_defl")
        assert susp["limit"] == pytest.approx(f * nominal["susp_defl"], rel=1e-12)
        # a tighter limit may make the problem infeasible, but never better
        assert doc["status"] in ("optimal", "infeasible"), (f, doc["status"], doc["message"])
        if doc["status"] == "optimal":
            assert susp["optimal"] <= susp["limit"] * (1 + PEAK_TOL)
            assert doc["objective"]["optimal"] >= prev * (1 - 1e-4), (f, doc["objective"], prev)
            prev = doc["objective"]["optimal"]
    assert results[1][1]["status"] == "optimal"  # 10 % tighter rattle space is still achievable


# --------------------------------------------------------------------------- objectives, subsets, qc2

@pytest.mark.parametrize("objective", ["vdv", "rms", "tire-load", "weighted:wrms=1,tire-load=0.001"])
def test_each_objective_solves_and_improves(tmp_path, capsys, objective):
    out = tmp_path / "o"
    code, so, se = run_cli(capsys, "optimize", "--objective", objective, *SHORT, "--out", str(out))
    assert code == 0, se
    doc = json.loads((out / "optimum.json").read_text())
    assert doc["status"] == "optimal"
    assert doc["objective"]["name"] == objective
    assert doc["objective"]["optimal"] < doc["objective"]["nominal"] * (1 - 1e-3)
    _, opt = read_csv(out / "optimal.csv")
    _, nom = read_csv(out / "nominal.csv")
    t = opt["t"]

    def value(cols):
        wr = wrms_of(cols, 1.0)
        rms = math.sqrt(trapezoid(cols["seat_acc"] ** 2, t) / 1.0)
        vdv = trapezoid(cols["seat_wacc"] ** 4, t) ** 0.25
        tl = math.sqrt(trapezoid(cols["tire_force"] ** 2, t) / 1.0)
        return {"wrms": wr, "rms": rms, "vdv": vdv, "tire-load": tl,
                "weighted:wrms=1,tire-load=0.001": wr + 0.001 * tl}[objective]

    assert doc["objective"]["nominal"] == pytest.approx(value(nom), rel=1e-4)
    assert doc["objective"]["optimal"] == pytest.approx(value(opt), rel=1e-4)
    assert doc["verification"]["rel_error"] < 0.01


def test_design_subset_keeps_the_others_at_nominal(tmp_path, capsys):
    out = tmp_path / "o"
    code, _, se = run_cli(capsys, "optimize", "--design", "b2,k2", *SHORT, "--out", str(out))
    assert code == 0, se
    doc = json.loads((out / "optimum.json").read_text())
    assert doc["status"] == "optimal"
    assert doc["parameters"]["b1"] == PAPER["b1"] and doc["parameters"]["k1"] == PAPER["k1"]
    assert doc["parameters"]["b2"] != PAPER["b2"] or doc["parameters"]["k2"] != PAPER["k2"]
    assert set(doc["bounds"]) == {"b2", "k2"}
    assert doc["objective"]["optimal"] < doc["objective"]["nominal"]


def test_qc2_model(tmp_path, capsys):
    out = tmp_path / "o"
    code, _, se = run_cli(capsys, "optimize", "--model", "qc2", "--objective", "rms", *SHORT,
                          "--out", str(out))
    assert code == 0, se
    doc = json.loads((out / "optimum.json").read_text())
    assert doc["status"] == "optimal"
    assert set(doc["parameters"]) == {"b2", "k2"}
    # no seat; lift-off is the one-sided hard limit
    assert {c["name"] for c in doc["constraints"]} == {"susp_defl", "tire_load", "lift_off"}
    assert doc["objective"]["optimal"] < doc["objective"]["nominal"]


# --------------------------------------------------------------------------- bad input, infeasible

BAD = [
    (["--objective", "comfort"], ["unknown objective", "comfort"]),
    (["--objective", "weighted:wrms=1,jerk=2"], ["unknown objective", "jerk"]),
    (["--design", "b1,m2"], ["unknown design variable", "m2"]),
    (["--limit", "rattle=0.01"], ["unknown limit", "rattle"]),
    (["--bounds", "b2=2000:1000"], ["b2", "LO must be < HI"]),
    (["--bounds", "k2=24000:24000"], ["k2", "LO must be < HI"]),
    (["--limit", "susp_defl=0"], ["susp_defl", "> 0"]),
    (["--limit", "tire_load=-0.5"], ["tire_load", "> 0"]),
]


@pytest.mark.parametrize("args,needles", BAD)
def test_bad_input_is_one_line_exit_2_and_nothing_written(tmp_path, capsys, monkeypatch, args, needles):
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "out"
    code, so, se = run_cli(capsys, "optimize", *args, "--out", str(out))
    assert code == 2
    lines = se.strip().splitlines()
    assert len(lines) == 1, se
    assert "Traceback" not in se
    for n in needles:
        assert n in lines[0], (n, lines[0])
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("text,needles", [
    ('objectiv = "wrms"\n', ["unknown key 'objectiv'", "did you mean 'objective'"]),
    ('[scenario]\nspeed = 40\n', ["unknown key 'speed'", "in [scenario]", "did you mean '"]),
])
def test_bad_config_key_names_the_nearest_key(tmp_path, capsys, monkeypatch, text, needles):
    monkeypatch.chdir(tmp_path)
    cfg = tmp_path / "opt.toml"
    cfg.write_text(text)
    code, _, se = run_cli(capsys, "optimize", "--config", str(cfg), "--out", str(tmp_path / "out"))
    assert code == 2
    lines = se.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in se, se
    assert "opt.toml" in lines[0]
    for n in needles:
        assert n in lines[0], (n, lines[0])
    assert [p.name for p in tmp_path.iterdir()] == ["opt.toml"]


def test_bad_input_as_a_process_has_no_traceback(tmp_path):
    out = tmp_path / "out"
    r = qcar("optimize", "--design", "b1,zz", "--out", str(out), cwd=tmp_path)
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr, r.stderr
    assert r.stdout == ""
    assert list(tmp_path.iterdir()) == []


def test_infeasible_limits_say_so_and_leave_no_optimum(tmp_path):
    out = tmp_path / "o"
    r = qcar("optimize", "--limit", "susp_defl=0.0001", "--duration", "1", "--lead-in", "0.5",
             "--grid-rate", "50", "--out", str(out))
    assert r.returncode not in (0, 2), r.stderr
    err = r.stderr.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in r.stderr, r.stderr
    assert "infeasible" in err[0].lower()
    assert "susp_defl" in err[0]
    assert "status: optimal" not in r.stdout
    assert not (out / "optimal.csv").exists()
    if (out / "optimum.json").exists():
        doc = json.loads((out / "optimum.json").read_text())
        assert doc["status"] == "infeasible"
        assert doc["verification"]["constraints_ok"] is False


def test_limits_tighter_than_nominal_may_cost_comfort_and_still_be_optimal():
    """The nominal design does not meet a limit 15 % below its own peak, so an optimum worse
    than nominal is the answer, not a failure (a feasible nominal start is compared with)."""
    from qcar.models.scenario import Scenario
    from qcar.optimizer.api import optimize

    sc = Scenario(duration_s=1.0, lead_in_s=1.0)
    base = optimize(scenario=sc)
    susp0 = next(c for c in base["constraints"] if c["name"] == "susp_defl")["nominal"]
    doc = optimize(scenario=sc, limits={"susp_defl": 0.85 * susp0})
    assert doc["status"] == "optimal", doc["message"]
    assert "does not meet these limits" in doc["message"]
    susp = next(c for c in doc["constraints"] if c["name"] == "susp_defl")
    assert susp["nominal"] > susp["limit"] and susp["optimal"] <= susp["limit"] * (1 + PEAK_TOL)
    assert susp["active"]
    assert doc["objective"]["optimal"] > doc["objective"]["nominal"]  # rattle space costs comfort
