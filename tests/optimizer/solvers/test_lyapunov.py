"""qcar optimize --statistic stationary: the Lyapunov NLP against independent references.

* The closed form. For the 2-DOF car with road velocity white (intensity q)
  and the tyre undamped, the body-acceleration variance from the I4 integral
  (tests/models/test_stationary_closed_form.py, with B = (0, kt c, kt k, 0) and
  A = (M m, (M+m) c, (M+m) k + M kt, c kt, k kt)) simplifies by hand to
  ``q (kt c / (2 M^2) + k^2 (M + m) / (2 c M^2))``: the optimal damping is
  ``c* = k sqrt((M + m) / kt)``, the minimum ``q k sqrt(kt (M + m)) / M^2``.
* The NLP's stationary values against ``models/stationary.py``, which builds
  its matrices through ``VehicleModel.matrices`` and solves the Lyapunov
  equation by eigendecomposition.
* The Gaussian exceedance probability against scipy.stats.
"""
import json
import math

import numpy as np
import pytest
from conftest import problem_of, qcar
from qcar.models import QC2, SEAT3, Scenario, comfort, simulate, stationary_rms
from qcar.models.parameters import G0
from qcar.optimizer.driver import optimize
from scipy.stats import norm

V = 40 / 3.6
# q of ISO 8608 class C at 40 km/h from the standard's definition: 1/2 of 4 pi^2 n0^2 Gd(n0) V
Q_C40 = 0.5 * 4 * math.pi ** 2 * 0.1 ** 2 * 256e-6 * V
LOOSE = {"susp_defl": 1.0, "tire_load": 10.0}


@pytest.mark.parametrize("over", [{}, {"k2": 15000.0}, {"ms": 250.0, "mu": 35.0, "k2": 40000.0,
                                                       "kt": 250000.0}])
def test_optimal_damping_equals_closed_form(over):
    p = {**QC2.nominal, **over}
    M, m, k, kt = p["ms"], p["mu"], p["k2"], p["kt"]
    c_star = k * math.sqrt((M + m) / kt)
    prob = problem_of(model="qc2", parameters=over, scenario=Scenario(), objective="rms", design=("b2",),
                      bounds={"b2": (0.2 * c_star, 5 * c_star)}, limits=LOOSE, statistic="stationary")
    res = optimize(prob)
    assert res.status == "optimal", res.message
    assert res.values["b2"] == pytest.approx(c_star, rel=1e-5)
    best = math.sqrt(Q_C40 * k * math.sqrt(kt * (M + m)) / M ** 2)
    assert res.objective_resim == pytest.approx(best, rel=1e-8)
    assert res.objective_solver == pytest.approx(best, rel=1e-8)


def test_closed_form_variance_matches_i4_off_the_optimum():
    # the hand simplification above, checked against the module's Lyapunov at other dampings
    for c in (600.0, 1550.0, 3000.0):
        p = {**QC2.nominal, "b2": c}
        M, m, k, kt = p["ms"], p["mu"], p["k2"], p["kt"]
        var = Q_C40 * (kt * c / (2 * M ** 2) + k ** 2 * (M + m) / (2 * c * M ** 2))
        assert float(stationary_rms(QC2, {"b2": c}, "C", V)["body_acc_rms"][0]) == pytest.approx(
            math.sqrt(var), rel=1e-9)


@pytest.mark.parametrize("road,kmh", [("iso8608:C", 40.0), ("iso8608:E", 90.0)])
def test_nlp_values_equal_models_stationary(road, kmh):
    from qcar.optimizer.lyapunov import LyapunovNLP

    prob = problem_of(model="seat3", scenario=Scenario(road=road, speed_kmh=kmh),
                      objective="weighted:wrms=1,tire-load=0.001",
                         limits={"susp_defl_rms": 1.0, "seat_defl_rms": 1.0, "tire_load_rms": 1.0},
                         statistic="stationary", sigma=2.5)
    nlp = LyapunovNLP(prob)
    designs = [{"b1": 500.0, "b2": 2500.0, "k1": 6000.0, "k2": 30000.0},
               {"b1": 1200.0, "b2": 900.0, "k1": 12000.0, "k2": 15000.0}]
    st = stationary_rms(SEAT3, {n: np.array([d[n] for d in designs]) for n in designs[0]},
                        road[-1], kmh / 3.6)
    load = (78.0 + 325.0 + 45.0) * G0
    g_of = __import__("casadi").Function("g", [nlp._nlp["x"], nlp._nlp["p"]], [nlp._nlp["g"]])
    for i, d in enumerate(designs):
        w = nlp.start_point(d)
        got = nlp.measure(w)
        # the decision vector solves the NLP's own Lyapunov block
        res = np.asarray(g_of(w, nlp.limit_vector(prob.limits))).reshape(-1)[:nlp.n_eq]
        assert np.abs(res).max() < 1e-7  # terms of the scaled residual are of order 1e2-1e3
        assert got["wrms"] == pytest.approx(st["seat_wrms"][i], rel=1e-9)
        assert got["tire-load"] == pytest.approx(st["tire_load_rms"][i], rel=1e-9)
        assert got["susp_defl"] == pytest.approx(2.5 * st["susp_defl_rms"][i], rel=1e-9)
        assert got["seat_defl"] == pytest.approx(2.5 * st["seat_defl_rms"][i], rel=1e-9)
        assert got["tire_load"] == pytest.approx(2.5 * st["tire_load_rms"][i] / load, rel=1e-9)
        assert got["tire_load_rms"] == pytest.approx(st["tire_load_rms"][i] / load, rel=1e-9)
        assert got["susp_defl_rms"] == pytest.approx(st["susp_defl_rms"][i], rel=1e-9)


def test_exceedance_probability_is_gaussian_two_sided():
    from qcar.optimizer.statistic import exceedance_probability

    for k in (1.0, 2.0, 3.0, 4.5):
        assert exceedance_probability(k) == pytest.approx(2 * norm.sf(k), rel=1e-12)
    assert exceedance_probability(3.0) == pytest.approx(0.0027, abs=1e-5)


def test_tighter_sigma_costs_comfort_and_holds_k_sigma():
    docs = {}
    for k in (2.0, 3.0):
        prob = problem_of(statistic="stationary", sigma=k,
                             limits={"susp_defl": 0.024, "seat_defl": 0.0138, "tire_load": 0.42})
        res = optimize(prob)
        assert res.status == "optimal", res.message
        docs[k] = res
        st = stationary_rms(SEAT3, prob.params_for(res.values), "C", V)
        # independent: K times the module's sigma is within every limit
        assert k * float(st["susp_defl_rms"][0]) <= 0.024 * (1 + 1e-6)
        assert k * float(st["seat_defl_rms"][0]) <= 0.0138 * (1 + 1e-6)
        assert k * float(st["tire_load_rms"][0]) / (448.0 * G0) <= 0.42 * (1 + 1e-6)
    # with K = 3 the same absolute limits bind harder than with K = 2
    assert docs[3.0].objective_resim > docs[2.0].objective_resim


# --------------------------------------------------------------------------- the CLI


@pytest.fixture(scope="module")
def default_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("stationary") / "run"
    r = qcar("optimize", "--statistic", "stationary", "--out", str(out))
    return r, out


def test_default_stationary_optimize(default_run):
    r, out = default_run
    assert r.returncode == 0, r.stderr
    doc = json.loads((out / "optimum.json").read_text())
    assert doc["status"] == "optimal"
    assert doc["statistic"]["name"] == "stationary" and doc["statistic"]["sigma"] == 3.0
    assert doc["solver"]["method"] == "lyapunov"
    nominal_p = {"b1": 850.0, "b2": 1550.0, "k1": 8550.0, "k2": 24000.0}
    st_nom = stationary_rms(SEAT3, None, "C", V)
    st_opt = stationary_rms(SEAT3, doc["parameters"], "C", V)
    assert doc["objective"]["nominal"] == pytest.approx(float(st_nom["seat_wrms"][0]), rel=1e-12)
    assert doc["objective"]["optimal"] == pytest.approx(float(st_opt["seat_wrms"][0]), rel=1e-9)
    assert doc["objective"]["optimal"] < doc["objective"]["nominal"]
    # default limits: the nominal design's own 3 sigma values, held by the optimum
    lim = {c["name"]: c["limit"] for c in doc["constraints"]}
    assert lim["susp_defl"] == pytest.approx(3 * float(st_nom["susp_defl_rms"][0]), rel=1e-12)
    assert 3 * float(st_opt["susp_defl_rms"][0]) <= lim["susp_defl"] * (1 + 1e-6)
    assert 3 * float(st_opt["seat_defl_rms"][0]) <= lim["seat_defl"] * (1 + 1e-6)
    # parameters_at_bound: recomputed from the bounds (0.5x-2x nominal)
    for n, v in doc["parameters"].items():
        lo, hi = 0.5 * nominal_p[n], 2 * nominal_p[n]
        near = abs(v - lo) <= 1e-3 * lo or abs(v - hi) <= 1e-3 * hi
        assert (n in doc["parameters_at_bound"]) == near, n
    for n, info in doc["parameters_at_bound"].items():
        assert f"{n} " in r.stdout and f"at {info['bound']} bound" in r.stdout
    # the long simulation: one road period (1/dn = 1000 m at 40 km/h = 90 s), within 2 %
    chk = doc["verification"]["simulation"]
    assert chk["duration_s"] >= 1000 / V - 1e-9 and chk["ok"]
    sc = Scenario(duration_s=chk["duration_s"])
    sim = simulate(SEAT3, doc["parameters"], sc, outputs=("seat_acc", "susp_defl"))
    assert float(comfort.rms(sim.signals["seat_wacc"], sc.dt)[0]) == pytest.approx(
        doc["objective"]["optimal"], rel=0.02)
    assert float(comfort.rms(sim.signals["susp_defl"], sc.dt)[0]) == pytest.approx(
        float(st_opt["susp_defl_rms"][0]), rel=0.02)
    assert "0.27%" in r.stdout


def test_narrow_road_band_fails_the_simulation_check(tmp_path):
    # without the wheel-hop band (5.6 Hz upper limit at 40 km/h), the simulated tyre load is far
    # below the white-noise Lyapunov value: the optimum must not be reported as verified
    out = tmp_path / "narrow"
    r = qcar("optimize", "--statistic", "stationary", "--road", "iso8608:C,nmax=0.5,dn=0.002",
             "--out", str(out))
    assert r.returncode == 1
    doc = json.loads((out / "optimum.json").read_text())
    assert doc["status"] == "failed" and "long simulation" in doc["message"]
    assert doc["parameters"] is None


@pytest.mark.parametrize("args,needle", [
    (["--statistic", "stationary", "--objective", "vdv"], "vdv"),
    (["--statistic", "stationary", "--road", "bump:h=0.05,l=0.5"], "ISO 8608"),
    (["--statistic", "stationary", "--road", "sine:a=0.01,wl=5"], "ISO 8608"),
    (["--statistic", "stationary", "--sigma", "0"], "--sigma"),
    (["--statistic", "stationary", "--sigma", "-2"], "--sigma"),
    (["--statistic", "bogus"], "unknown statistic"),
    (["--sigma", "2"], "--sigma"),
    (["--statistic", "stationary", "--method", "shooting"], "--method"),
    (["--statistic", "stationary", "--set", "bt=50"], "bt > 0"),
])
def test_bad_stationary_input(tmp_path, capsys, args, needle):
    from qcar.optimizer.cli import main

    out = tmp_path / "o"
    code = main(["optimize", *args, "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2
    assert needle in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_bad_stationary_input_is_one_line(tmp_path):
    out = tmp_path / "o"
    r = qcar("optimize", "--statistic", "stationary", "--objective", "vdv", "--out", str(out))
    assert r.returncode == 2 and not out.exists()
    assert len(r.stderr.strip().splitlines()) == 1 and "vdv" in r.stderr


def test_parameters_at_bound_rule():
    from qcar.optimizer.bounds import parameters_at_bound

    b = {"a": (100.0, 200.0), "b": (0.0, 10.0), "c": (1.0, 2.0)}
    got = parameters_at_bound({"a": 100.09, "b": 0.009, "c": 1.5}, b)
    assert got["a"]["bound"] == "lower" and got["b"]["bound"] == "lower" and "c" not in got
    got = parameters_at_bound({"a": 199.7, "b": 0.02, "c": 1.9985}, b)
    assert got == {"c": {"bound": "upper", "limit": 2.0, "value": 1.9985}}


# --------------------------------------------------------------------------- pareto and studies


def test_stationary_pareto_front_holds_its_limits():
    from qcar.optimizer import pareto

    prob = problem_of(statistic="stationary")
    front = pareto.compute(prob, "susp_defl", points=4, jobs=1)
    assert [p.status for p in front.points] == ["optimal"] * 4
    assert front.simulation_check["ok"]
    prev = math.inf
    for p in front.points:
        st = stationary_rms(SEAT3, prob.params_for(p.values), "C", V)
        # independent: 3 sigma of the module's suspension deflection within the swept limit
        assert 3 * float(st["susp_defl_rms"][0]) <= p.limit * (1 + 1e-6)
        assert p.objective == pytest.approx(float(st["seat_wrms"][0]), rel=1e-9)
        assert p.objective < prev  # looser rattle space, better comfort
        prev = p.objective
    doc = pareto.document(front)
    assert doc["statistic"]["name"] == "stationary" and doc["solver"]["method"] == "lyapunov"
    assert doc["nominal"]["tradeoff_value"] == pytest.approx(
        3 * float(stationary_rms(SEAT3, None, "C", V)["susp_defl_rms"][0]), rel=1e-12)


def _study(tmp_path, text):
    f = tmp_path / "s.toml"
    f.write_text(text)
    return f


def test_stationary_optimize_study(tmp_path):
    import csv

    f = _study(tmp_path, 'kind = "optimize"\n[[vary]]\nname = "road"\nvalues = ["iso8608:B", '
                         '"iso8608:D"]\n[optimize]\nstatistic = "stationary"\n')
    r = qcar("study", str(f), "--out", str(tmp_path / "o"), "--quiet", "--jobs", "1")
    assert r.returncode == 0, r.stderr
    rows = list(csv.DictReader((tmp_path / "o" / "cases.csv").open()))
    for row, cls in zip(rows, "BD"):
        assert row["status"] == "optimal"
        st = stationary_rms(SEAT3, None, cls, V)
        assert float(row["objective_nominal"]) == pytest.approx(float(st["seat_wrms"][0]), rel=1e-9)


@pytest.mark.parametrize("body,needle", [
    ('[optimize]\nstatistic = "stationry"\n', "unknown statistic"),
    ('[optimize]\nstatistic = "stationary"\nsigma = -1\n', "--sigma"),
    ('[optimize]\nsigma = 2\n', "sigma"),
    ('[scenario]\nroad = "step:h=0.05"\n[optimize]\nstatistic = "stationary"\n', "ISO 8608"),
])
def test_bad_stationary_study(tmp_path, body, needle):
    f = _study(tmp_path, 'kind = "optimize"\n' + body)
    r = qcar("study", str(f), "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and needle in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()
