"""Validity warnings: tyre lift-off, rattle space and sampling, in every command.

References are physical, not the code's: lift-off is a peak dynamic tyre force
equal to the static load (m g, checked from the written time series), the
Nyquist frequency is 1/(2 dt) and the ISO 8608 band top is nmax v.
"""
import csv
import json

import numpy as np
import pandas as pd
import pytest
from qcar.models import validity
from qcar.models.parameters import G0
from qcar.models.scenario import Scenario
from qcar.optimizer.driver import classify


def test_lift_off_at_a_ratio_of_one_only():
    assert validity.physical({"tire_lift_off_ratio": 0.999}) == []
    (f,) = validity.physical({"tire_lift_off_ratio": 1.0})
    assert f.code == "tyre_lift_off" and f.limit == 1.0
    # a compression peak of twice the static load is a heavy load, not a lift-off
    assert validity.physical({"tire_load_ratio_max": 2.16, "tire_lift_off_ratio": 0.725}) == []


W = (78 + 325 + 45) * 9.80665  # the nominal car's static wheel load (N), from its masses and g


@pytest.mark.parametrize("road,lo,hi,lifts", [
    ("step:h=0.05", -2.161, 0.725, False),       # only compresses the tyre
    ("bump:h=0.05,l=0.5", -1.608, 2.277, True),  # throws the wheel off the road
    ("bump:h=0.02,l=0.5", -0.643, 0.907, False),
])
def test_lift_off_is_on_the_unloading_side(road, lo, hi, lifts):
    """The road pushes the wheel with W - f, f = kt (x3 - xr): f is computed here from the
    simulated wheel and road heights, W from the masses; the tyre leaves the road at f = +W."""
    from qcar.models.linear import simulate
    from qcar.models.metrics import batch_metrics
    from qcar.models.vehicle import MODELS

    model = MODELS["seat3"]
    sc = Scenario(road=road, duration_s=2.0, lead_in_s=0.5)
    sim = simulate(model, model.params({}), sc)
    xr = sc.road_samples()[sc.lead_steps:]
    f = 190000.0 * (sim.signals["wheel_disp"][0] - xr)  # bt = 0
    assert f.min() / W == pytest.approx(lo, abs=1e-3) and f.max() / W == pytest.approx(hi, abs=1e-3)
    flat = {k: float(v[0]) for k, v in batch_metrics(sim).items()}
    assert flat["tire_lift_off_ratio"] == pytest.approx(f.max() / W, rel=1e-9)
    assert flat["tire_load_ratio_max"] == pytest.approx(np.abs(f).max() / W, rel=1e-9)
    codes = [x.code for x in validity.physical(flat)]
    assert codes == (["tyre_lift_off"] if lifts else [])


def test_lift_off_ratio_includes_the_tyre_damper():
    """With bt > 0 the tyre force is kt (x3 - xr) + bt (x3' - xr'); the road's slope
    from finite differences of the road samples, the wheel's velocity simulated."""
    from qcar.models.linear import simulate
    from qcar.models.metrics import batch_metrics
    from qcar.models.vehicle import MODELS

    model = MODELS["seat3"]
    sc = Scenario(road="bump:h=0.05,l=0.5", duration_s=1.0, lead_in_s=0.2, dt=1e-4)
    sim = simulate(model, model.params({"bt": 300.0}), sc)
    z = sc.road_samples()
    zr, vr = z[sc.lead_steps:], np.gradient(z, sc.dt)[sc.lead_steps:]
    w = sim.signals
    f = 190000.0 * (w["wheel_disp"][0] - zr) + 300.0 * (w["wheel_vel"][0] - vr)
    ratio = float(batch_metrics(sim)["tire_lift_off_ratio"][0])
    assert ratio == pytest.approx(f.max() / W, rel=2e-3) and ratio > 1


def test_rattle_space_flags_only_what_exceeds_it():
    flat = {"tire_load_ratio_max": 0.3, "suspension_defl_max": 0.021, "seat_suspension_defl_max": 0.01}
    codes = [f.code for f in validity.physical(flat, {"rattle_space": 0.02, "seat_rattle_space": 0.02})]
    assert codes == ["rattle_space"]
    with pytest.raises(ValueError, match="rattle_space"):
        validity.split_rattle({"rattle_space": -1.0})


@pytest.mark.parametrize("fields,codes", [
    ({}, []),
    ({"dt": 0.1}, ["road_aliasing", "weighting_aliasing"]),     # 31 Hz road band, 5 Hz Nyquist
    ({"speed_kmh": 1e4}, ["road_aliasing"]),                     # 2.83/m x 2778 m/s = 7.9 kHz > 500 Hz
    ({"dt": 0.006}, ["weighting_aliasing"]),                     # 83 Hz Nyquist: road 31 Hz fine, Wk not
    ({"road": "bump:h=0.05,l=0.5", "speed_kmh": 200, "dt": 0.005}, ["bump_unresolved"]),  # 1.8 samples
])
def test_sampling_findings(fields, codes):
    sc = Scenario(**fields)
    assert [f.code for f in validity.sampling(sc)] == codes


def test_weighting_band_is_one_finding_for_every_command():
    """The record-only check qcar comfort uses: below 2 x 89.8 Hz (the 80 Hz band's upper edge)
    sampling cannot honour Wk."""
    assert validity.weighting_band(1 / 200) == []
    (f,) = validity.weighting_band(1 / 100)
    assert f.code == "weighting_aliasing" and f.value == pytest.approx(100.0)
    assert f.limit == pytest.approx(2 * 80 * 10 ** (1 / 20))
    # the simulator's check gives the same record (the 31 Hz road band is below 50 Hz)
    assert validity.sampling(Scenario(dt=1 / 100)) == [f]


def test_classify_never_accepts_lift_off_whatever_the_limit():
    status, msg = classify(True, "Solve_Succeeded", {"tire_load": 1.004, "lift_off": 1.004},
                           {"tire_load": 5.0})
    assert status == "failed" and "lifts off" in msg
    # a compression peak above the static load is not a lift-off
    assert classify(True, "Solve_Succeeded", {"tire_load": 2.2, "lift_off": 0.99},
                    {"tire_load": 5.0})[0] == "optimal"
    # the hard limit 1/1.001, within the 0.1 % rule, and beyond it
    hard = {"tire_load": 5.0, "lift_off": 1 / 1.001}
    assert classify(True, "Solve_Succeeded", {"tire_load": 1.2, "lift_off": 0.9995}, hard)[0] == "optimal"
    assert classify(True, "Solve_Succeeded", {"tire_load": 1.2, "lift_off": 1.0005}, hard)[0] != "optimal"


def test_simulate_flags_lift_off_on_the_bump(tmp_path, cli):
    code, _, err = cli("simulate", "--road", "bump:h=0.05,l=0.5", "--set", "rattle_space=0.03",
                        "--out", tmp_path / "b")
    assert code == 0
    doc = json.loads((tmp_path / "b" / "metrics.json").read_text())
    ts = pd.read_csv(tmp_path / "b" / "timeseries.csv")
    static = (78 + 325 + 45) * G0
    assert ts["tire_force"].max() / static > 1  # independent: the unloading force exceeds m g
    codes = [w["code"] for w in doc["warnings"]]
    assert codes == ["tyre_lift_off", "rattle_space"]
    assert doc["tire"]["lift_off_ratio"] == pytest.approx(ts["tire_force"].max() / static, rel=1e-9)
    assert np.abs(ts["susp_defl"]).max() > 0.03
    assert "warning" in err and "lifts off" in err and "rattle_space" in err
    assert doc["rattle_space"] == {"rattle_space": 0.03}


def test_simulate_does_not_flag_the_step(tmp_path, cli):
    """The 5 cm step compresses the tyre to 2.16 x the static load but never unloads it
    past 0.73 x: the tyre stays on the road."""
    code, _, err = cli("simulate", "--road", "step:h=0.05", "--duration", "2", "--out", tmp_path / "s")
    assert code == 0 and "lifts off" not in err
    doc = json.loads((tmp_path / "s" / "metrics.json").read_text())
    ts = pd.read_csv(tmp_path / "s" / "timeseries.csv")
    static = (78 + 325 + 45) * G0
    assert ts["tire_force"].min() / static < -2 and ts["tire_force"].max() / static < 1
    assert doc["warnings"] == []


def test_simulate_default_is_valid_and_silent(tmp_path, cli):
    code, _, err = cli("simulate", "--out", tmp_path / "d", "--duration", "1")
    assert code == 0 and "warning" not in err
    assert json.loads((tmp_path / "d" / "metrics.json").read_text())["warnings"] == []


def test_simulate_warns_of_aliasing(tmp_path, cli):
    code, _, err = cli("simulate", "--dt", "0.1", "--out", tmp_path / "a")
    assert code == 0 and "Nyquist" in err
    doc = json.loads((tmp_path / "a" / "metrics.json").read_text())
    assert {w["code"] for w in doc["warnings"]} == {"road_aliasing", "weighting_aliasing"}


def test_bad_rattle_space_is_a_usage_error(tmp_path, cli):
    code, out, err = cli("simulate", "--set", "rattle_space=0", "--out", tmp_path / "x")
    assert code == 2 and "rattle_space" in err and not (tmp_path / "x").exists()


def test_study_cases_carry_a_warnings_column(tmp_path, cli):
    code, _, err = cli("study", "studies/road_classes.toml", "--out", tmp_path / "s", "--quiet")
    assert code == 0
    with open(tmp_path / "s" / "cases.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    for r in rows:
        lifts = float(r["tire_lift_off_ratio"]) >= 1
        assert ("tyre_lift_off" in r["warnings"]) == lifts, r["road"]
        assert float(r["tire_lift_off_ratio"]) <= float(r["tire_load_ratio_max"])
    assert any(float(r["tire_lift_off_ratio"]) >= 1 for r in rows)  # class E lifts off
    assert "tyre lift off" in err


def _resimulated_ratios(doc):
    """(max f / W, max |f| / W) of optimum.json's design, simulated here with the
    tyre force from the wheel and road heights (bt = 0) and W from the masses."""
    from qcar.models.linear import simulate
    from qcar.models.vehicle import MODELS

    model = MODELS[doc["model"]]
    sc = Scenario(**doc["scenario"])
    sim = simulate(model, model.params(doc["parameters"]), sc)
    f = 190000.0 * (sim.signals["wheel_disp"][0] - sc.road_samples()[sc.lead_steps:])
    return f.max() / W, np.abs(f).max() / W


def test_optimize_holds_lift_off_one_sided_and_leaves_tire_load_uncapped(tmp_path, cli):
    """Class E, 1 s: the comfort optimum would unload the tyre past lift-off; the one-sided
    hard limit holds it (re-simulated max f / W <= 1/1.001 within the 0.1 % rule), while
    the user's tire_load limit of 3 is kept as given."""
    code, _, err = cli("optimize", "--method", "shooting", "--road", "iso8608:E", "--duration", "1",
                        "--lead-in", "0.5", "--validate", "0", "--quiet", "--limit", "tire_load=3",
                        "--limit", "susp_defl=0.2", "--limit", "seat_defl=0.2", "--out", tmp_path / "o")
    assert code == 0, err
    doc = json.loads((tmp_path / "o" / "optimum.json").read_text())
    lim = {c["name"]: c for c in doc["constraints"]}
    assert lim["tire_load"]["limit"] == 3 and lim["tire_load"]["limit_source"] == "user"
    assert lim["lift_off"]["limit"] == pytest.approx(1 / 1.001, rel=1e-12)
    assert lim["lift_off"]["limit_source"] == "lift-off (hard limit)"
    lift, load = _resimulated_ratios(doc)
    assert lift <= 1 / 1.001 * (1 + 1e-3)
    assert lift > 0.99  # it binds: without it the optimum would unload further


@pytest.mark.parametrize("method", ["shooting", "collocation"])
def test_optimize_on_the_step_is_not_capped_by_lift_off(tmp_path, cli, method):
    """The 5 cm step loads the tyre to 2.16 x static but never lifts it: a tire_load limit
    of 2.5 is feasible (it was capped to 0.999, infeasible, when lift-off read |f|)."""
    code, _, err = cli("optimize", "--method", method, "--global", "off", "--road", "step:h=0.05",
                        "--duration", "1", "--lead-in", "0.5", "--limit", "tire_load=2.5", "--validate", "0",
                        "--quiet", "--out", tmp_path / "o")
    assert code == 0, err
    doc = json.loads((tmp_path / "o" / "optimum.json").read_text())
    assert doc["status"] == "optimal"
    tl = next(c for c in doc["constraints"] if c["name"] == "tire_load")
    assert tl["limit"] == 2.5 and tl["limit_source"] == "user"
    lift, load = _resimulated_ratios(doc)
    assert load > 2 and lift < 1
    assert "lifts off" not in err


def test_optimize_on_a_lifting_road_is_never_optimal(tmp_path, cli):
    """Class E: the nominal design lifts off (unloading ratio 1.385); even with a loose
    user tire_load limit the optimum may not: the one-sided lift-off hard limit holds
    it, the status is not optimal unless the re-simulated unloading ratio is below 1,
    and the nominal lift-off is reported."""
    code, _, err = cli("optimize", "--method", "shooting", "--road", "iso8608:E",
                        "--limit", "tire_load=3", "--limit", "susp_defl=0.2", "--limit", "seat_defl=0.2",
                        "--out", tmp_path / "o")
    doc = json.loads((tmp_path / "o" / "optimum.json").read_text())
    lift = next(c for c in doc["constraints"] if c["name"] == "lift_off")
    assert lift["limit"] < 1 and lift["limit_source"] == "lift-off (hard limit)"
    assert doc["measures"]["nominal"]["lift_off"] == pytest.approx(1.385, abs=1e-3)
    assert any(w["code"] == "tyre_lift_off" and w["message"].startswith("nominal") for w in doc["warnings"])
    assert "lifts off" in err
    if doc["status"] == "optimal":
        assert code == 0 and _resimulated_ratios(doc)[0] < 1
    else:
        assert code == 1
