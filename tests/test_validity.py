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
    assert validity.physical({"tire_load_ratio_max": 0.999}) == []
    (f,) = validity.physical({"tire_load_ratio_max": 1.0})
    assert f.code == "tyre_lift_off" and f.limit == 1.0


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
    status, msg = classify(True, "Solve_Succeeded", {"tire_load": 1.004}, {"tire_load": 5.0})
    assert status == "failed" and "lifts off" in msg
    assert classify(True, "Solve_Succeeded", {"tire_load": 0.99}, {"tire_load": 5.0})[0] == "optimal"


def test_simulate_flags_lift_off_on_the_bump(tmp_path, cli):
    code, _, err = cli("simulate", "--road", "bump:h=0.05,l=0.5", "--set", "rattle_space=0.03",
                        "--out", tmp_path / "b")
    assert code == 0
    doc = json.loads((tmp_path / "b" / "metrics.json").read_text())
    ts = pd.read_csv(tmp_path / "b" / "timeseries.csv")
    static = (78 + 325 + 45) * G0
    assert np.abs(ts["tire_force"]).max() / static > 1  # independent: the force exceeds m g
    codes = [w["code"] for w in doc["warnings"]]
    assert codes == ["tyre_lift_off", "rattle_space"]
    assert np.abs(ts["susp_defl"]).max() > 0.03
    assert "warning" in err and "lifts off" in err and "rattle_space" in err
    assert doc["rattle_space"] == {"rattle_space": 0.03}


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
        lifts = float(r["tire_load_ratio_max"]) >= 1
        assert ("tyre_lift_off" in r["warnings"]) == lifts, r["road"]
    assert any(float(r["tire_load_ratio_max"]) >= 1 for r in rows)  # class E lifts off
    assert "tyre lift off" in err


def test_optimize_on_a_lifting_road_is_never_optimal(tmp_path, cli):
    """Class E: the nominal design lifts off (1.57); even with a loose user limit the
    optimum may not: the tyre-load limit is capped below 1, the status is not optimal
    unless the re-simulated ratio is below 1, and the nominal lift-off is reported."""
    code, _, err = cli("optimize", "--method", "shooting", "--road", "iso8608:E",
                        "--limit", "tire_load=3", "--limit", "susp_defl=0.2", "--limit", "seat_defl=0.2",
                        "--out", tmp_path / "o")
    doc = json.loads((tmp_path / "o" / "optimum.json").read_text())
    tl = next(c for c in doc["constraints"] if c["name"] == "tire_load")
    assert tl["limit"] < 1 and tl["limit_source"] == "lift-off (hard limit)"
    assert doc["measures"]["nominal"]["tire_load"] > 1
    assert any(w["code"] == "tyre_lift_off" and w["message"].startswith("nominal") for w in doc["warnings"])
    assert "lifts off" in err
    if doc["status"] == "optimal":
        assert code == 0 and doc["measures"]["optimal"]["tire_load"] < 1
    else:
        assert code == 1
