"""qcar optimize of a nonlinear car, end to end: its files name the elements' design variables."""
import json
import sys

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


def test_optimize_a_dual_rate_car_writes_its_rebound_rate(cli, tmp_path):
    from conftest import problem_of

    out = tmp_path / "o"
    code, stdout, err = cli("optimize", "--design", "b2,b2_rebound,k2", "--duration", "1", "--lead-in", "0.5",
                            "--quiet", "--out", out)
    assert code == 0, err
    doc = json.loads((out / "optimum.json").read_text())
    assert doc["status"] == "optimal"
    assert set(doc["parameters"]) >= {"b2", "b2_rebound", "k2"}
    assert "event-located" in doc["verification"]["simulator"]
    design = tomllib.loads((out / "design.toml").read_text())["parameters"]
    assert design["b2_rebound"] == doc["parameters"]["b2_rebound"]
    assert f"--set b2_rebound={doc['parameters']['b2_rebound']!r}" in stdout
    # the reported optimum is the exact nonlinear simulator's value at that design
    prob = problem_of(scenario={"duration_s": 1.0, "lead_in_s": 0.5}, design=("b2", "b2_rebound", "k2"))
    values = {n: doc["parameters"][n] for n in ("b2", "b2_rebound", "k2")}
    assert abs(prob.evaluate(values)["wrms"] / doc["objective"]["optimal"] - 1) < 1e-9


def test_airborne_time_is_reported_without_a_limit(cli, tmp_path):
    out = tmp_path / "o"
    code, _, err = cli("optimize", "--design", "b2,k2", "--set", "tire_lift_off=1",
                       "--road", "bump:h=0.05,l=0.5",
                       "--duration", "2", "--lead-in", "0.5", "--method", "shooting", "--global", "off",
                       "--quiet", "--out", out)
    assert code == 0, err
    doc = json.loads((out / "optimum.json").read_text())
    assert "airborne_time" not in {c["name"] for c in doc["constraints"]}
    assert "lift_off" not in {c["name"] for c in doc["constraints"]}
    assert doc["tire"]["airborne_s"] == doc["measures"]["optimal"]["airborne_time"] > 0
