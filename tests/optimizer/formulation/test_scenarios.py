"""Load cases ([[scenarios]]): one design, every limit in every case, mean or worst case.

Each case's values are recomputed with models/stationary.py for the case's
own vehicle and speed; the limits by default are each case's nominal values.
"""
import pytest
from conftest import problem_of
from qcar.models import SEAT3, Scenario, stationary_rms
from qcar.models.parameters import G0
from qcar.optimizer.driver import optimize
from qcar.optimizer.writers import optimum_document as document

CASES = [{"speed_kmh": 40, "parameters": {"mp": 55}, "weight": 1},
         {"speed_kmh": 80, "parameters": {"mp": 110}, "weight": 3}]


def lyap(params, kmh):
    st = stationary_rms(SEAT3, params, "C", kmh / 3.6)
    load = (params.get("mp", 78.0) + 325.0 + 45.0) * G0
    return {"wrms": float(st["seat_wrms"][0]), "susp_defl": 3 * float(st["susp_defl_rms"][0]),
            "seat_defl": 3 * float(st["seat_defl_rms"][0]),
            "tire_load": 3 * float(st["tire_load_rms"][0]) / load}


@pytest.fixture(scope="module")
def solved():
    out = {}
    for how in ("mean", "max"):
        prob = problem_of(statistic="stationary", scenarios=CASES, aggregate=how)
        res = optimize(prob)
        out[how] = (prob, res, document(res))
    return out


@pytest.mark.parametrize("how", ["mean", "max"])
def test_every_limit_holds_in_every_case(solved, how):
    prob, res, doc = solved[how]
    assert res.status == "optimal", res.message
    objs = []
    for entry, doc_case in zip(CASES, doc["scenarios"]):
        nom = lyap(entry["parameters"], entry["speed_kmh"])
        opt = lyap({**entry["parameters"], **res.values}, entry["speed_kmh"])
        for c in doc_case["constraints"]:
            assert c["limit"] == pytest.approx(nom[c["name"]], rel=1e-9)  # the case's own nominal
            assert opt[c["name"]] <= c["limit"] * (1 + 1e-6), (doc_case["name"], c["name"])
            assert c["optimal"] == pytest.approx(opt[c["name"]], rel=1e-9)
        assert doc_case["objective"]["optimal"] == pytest.approx(opt["wrms"], rel=1e-9)
        assert doc_case["simulation_check"]["ok"]
        objs.append(opt["wrms"])
    agg = max(objs) if how == "max" else (objs[0] + 3 * objs[1]) / 4
    assert doc["objective"]["optimal"] == pytest.approx(agg, rel=1e-9)
    assert doc["aggregate"] == how and len(doc["scenarios"]) == 2


def test_worst_case_optimum_has_the_better_worst_case(solved):
    worst = {how: max(c["objective"]["optimal"] for c in solved[how][2]["scenarios"])
             for how in ("mean", "max")}
    means = {how: sum(w * c["objective"]["optimal"] for w, c in zip((1, 3), solved[how][2]["scenarios"])) / 4
             for how in ("mean", "max")}
    assert worst["max"] <= worst["mean"] * (1 + 1e-9)
    assert means["mean"] <= means["max"] * (1 + 1e-9)


def test_one_scenario_equals_the_plain_problem():
    plain = optimize(problem_of(scenario=Scenario(speed_kmh=60), statistic="stationary"))
    one = optimize(problem_of(statistic="stationary", scenarios=[{"speed_kmh": 60}]))
    for n in plain.values:
        assert one.values[n] == pytest.approx(plain.values[n], rel=1e-6)


def test_shared_and_per_case_limits():
    cases = [{"speed_kmh": 40, "limits": {"susp_defl": 0.02}}, {"speed_kmh": 80}]
    prob = problem_of(statistic="stationary", scenarios=cases, limits={"susp_defl": 0.03})
    assert prob.cases[0].problem.limits["susp_defl"] == 0.02
    assert prob.cases[1].problem.limits["susp_defl"] == 0.03
    res = optimize(prob)
    assert res.status == "optimal", res.message
    assert lyap(res.values, 40)["susp_defl"] <= 0.02 * (1 + 1e-6)
    assert lyap(res.values, 80)["susp_defl"] <= 0.03 * (1 + 1e-6)


@pytest.mark.parametrize("body,needle", [
    ('[[scenarios]]\nsped_kmh = 40\n', "scenario 1: unknown key 'sped_kmh'"),
    ('[[scenarios]]\nspeed_kmh = 40\n[[scenarios]]\nweight = 0\n', "scenario 2: weight"),
    ('[[scenarios]]\nweight = -1\n', "weight"),
    ('aggregate = "worst"\n[[scenarios]]\nspeed_kmh = 40\n', "unknown aggregate"),
    ('[[scenarios]]\n[scenarios.parameters]\nb2 = 1000\n', "design variable"),
    ('[[scenarios]]\n[scenarios.parameters]\nmq = 1000\n', "mq"),
    ('[[scenarios]]\nroad = "bump:h=0.05,l=0.5"\n', "ISO 8608"),
])
def test_bad_scenarios_are_one_line_errors(tmp_path, capsys, body, needle):
    from qcar.optimizer.cli import main

    f = tmp_path / "c.toml"
    f.write_text('statistic = "stationary"\n' + body)
    out = tmp_path / "o"
    code = main(["optimize", "--config", str(f), "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists()


def test_study_with_load_cases(tmp_path):
    import csv
    import subprocess
    import sys

    f = tmp_path / "s.toml"
    f.write_text('kind = "optimize"\n[optimize]\nstatistic = "stationary"\naggregate = "max"\n'
                 '[[optimize.scenarios]]\nspeed_kmh = 40\nparameters = { mp = 55 }\n'
                 '[[optimize.scenarios]]\nspeed_kmh = 80\nparameters = { mp = 110 }\n')
    r = subprocess.run([sys.executable, "-m", "qcar", "study", str(f), "--out", str(tmp_path / "o"),
                        "--quiet", "--jobs", "1"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    row = next(csv.DictReader((tmp_path / "o" / "cases.csv").open()))
    assert row["status"] == "optimal"
    opt = {n: float(row[f"opt_{n}"]) for n in ("b1", "b2", "k1", "k2")}
    objs = [lyap({"mp": 55, **opt}, 40)["wrms"], lyap({"mp": 110, **opt}, 80)["wrms"]]
    assert float(row["scenario_1_objective_optimal"]) == pytest.approx(objs[0], rel=1e-9)
    assert float(row["scenario_2_objective_optimal"]) == pytest.approx(objs[1], rel=1e-9)
    assert float(row["objective_optimal"]) == pytest.approx(max(objs), rel=1e-9)
    assert row["worst_case"] == ("mp=55, 40 km/h" if objs[0] > objs[1] else "mp=110, 80 km/h")


def test_study_bad_load_case_key(tmp_path):
    import subprocess
    import sys

    f = tmp_path / "s.toml"
    f.write_text('kind = "optimize"\n[optimize]\nstatistic = "stationary"\n'
                 '[[optimize.scenarios]]\nweigth = 2\n')
    r = subprocess.run([sys.executable, "-m", "qcar", "study", str(f), "--out", str(tmp_path / "o")],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "scenario 1: unknown key 'weigth'" in r.stderr
    assert not (tmp_path / "o").exists()


# --------------------------------------------------------------------------- record load cases

REC = [{"speed_kmh": 40, "seed": 1, "parameters": {"mp": 55}},
       {"speed_kmh": 60, "seed": 2, "parameters": {"mp": 110}}]
SHORT_REC = Scenario(duration_s=1.0, lead_in_s=0.5)


def test_record_load_cases_hold_every_limit_on_resimulation():
    import numpy as np
    from qcar.models import simulate
    from qcar.optimizer.collocation import Grid

    prob = problem_of(scenario=SHORT_REC, scenarios=REC, aggregate="max")
    res = optimize(prob, grid=Grid(intervals_per_s=100))
    assert res.status == "optimal", res.message
    doc = document(res)
    objs = []
    for entry, case in zip(REC, doc["scenarios"]):
        sc = Scenario(duration_s=1.0, lead_in_s=0.5, speed_kmh=entry["speed_kmh"], seed=entry["seed"])
        both = {k: np.array([v, res.values.get(k, v)]) for k, v in
                {**SEAT3.nominal, **entry["parameters"]}.items()}
        sim = simulate(SEAT3, both, sc)
        load = (entry["parameters"]["mp"] + 325.0 + 45.0) * G0
        peak = {"susp_defl": np.abs(sim.signals["susp_defl"]).max(axis=1),
                "seat_defl": np.abs(sim.signals["seat_defl"]).max(axis=1),
                "tire_load": np.abs(sim.signals["tire_force"]).max(axis=1) / load}
        for c in case["constraints"]:
            # the default limit is the case's own nominal peak (or its collocation value, 0.1 % apart)
            assert c["limit"] == pytest.approx(peak[c["name"]][0], rel=2e-3)
            assert peak[c["name"]][1] <= c["limit"] * 1.01, (case["name"], c["name"])
        aw = np.sqrt(np.trapezoid(sim.signals["seat_wacc"] ** 2, dx=sc.dt, axis=1) / 1.0)
        assert case["objective"]["optimal"] == pytest.approx(aw[1], rel=1e-9)
        objs.append(aw)
    assert doc["objective"]["optimal"] == pytest.approx(max(o[1] for o in objs), rel=1e-9)
    assert doc["objective"]["optimal"] < max(o[0] for o in objs)  # the worst case improves


def test_the_sample_cap_counts_the_weighting_padding():
    """The Wk weighting pads a record with about 7.8 s of zeros (less the lead-in), allocated with
    it: a drive that fits the 5,000,000-sample cap alone but not with its padding is refused
    before any work. Figures from ISO 2631-1's Wk impulse response, not from the scenario code."""
    from qcar.models.scenario import MAX_SAMPLES, Scenario, ScenarioError
    from qcar.models.weighting import pad_seconds

    dt = 1e-4
    pad = pad_seconds("wk", 0.0)
    assert 7.0 < pad < 9.0  # the Wk impulse response decays over seconds, not milliseconds
    fits_alone = (MAX_SAMPLES - 1) * dt - 1.0  # duration whose record alone fits, with 1 s to spare
    with pytest.raises(ScenarioError, match="padding"):
        Scenario(duration_s=fits_alone, lead_in_s=0.0, dt=dt)
    # the same drive with room for its padding is accepted
    Scenario(duration_s=fits_alone - pad - 1.0, lead_in_s=0.0, dt=dt)
