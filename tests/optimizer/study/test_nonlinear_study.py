"""Studies of nonlinear cars: the shipped files load, an optimize study varies its design variables
and checks each optimum on unseen seeds."""
import csv
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]

STUDY = '''name = "nl"
kind = "optimize"
[scenario]
duration_s = 0.5
lead_in_s = 0.3
[[vary]]
name = "design"
values = [["b2", "k2"], ["b2", "b2_rebound", "k2"]]
[optimize]
method = "shooting"
validate = 2
'''


@pytest.mark.parametrize("name,cases", [("dual_rate.toml", 24), ("nonlinear_vs_linear.toml", 4)])
def test_shipped_nonlinear_studies_load(name, cases):
    from qcar.optimizer.study import load_study

    study = load_study(ROOT / "studies" / name)
    assert len(study.cases) == cases


def test_an_optimize_study_varies_the_design(cli, tmp_path):
    from conftest import problem_of

    (tmp_path / "s.toml").write_text(STUDY)
    code, _, err = cli("study", tmp_path / "s.toml", "--out", tmp_path / "o", "--quiet", "--jobs", "1")
    assert code == 0, err
    rows = list(csv.DictReader((tmp_path / "o" / "cases.csv").open()))
    assert [r["design"] for r in rows] == ["b2,k2", "b2,b2_rebound,k2"]
    assert all(r["status"] == "optimal" for r in rows)
    assert rows[0]["opt_b2_rebound"] == "" and float(rows[1]["opt_b2_rebound"]) > 0
    # each row is the optimum qcar optimize finds for that design, verified on the exact simulator
    sc = {"duration_s": 0.5, "lead_in_s": 0.3}
    dual = problem_of(scenario=sc, design=("b2", "b2_rebound", "k2"))
    values = {n: float(rows[1][f"opt_{n}"]) for n in ("b2", "b2_rebound", "k2")}
    assert dual.evaluate(values)["wrms"] == pytest.approx(float(rows[1]["objective_optimal"]), rel=1e-9)
    # the dual-rate car contains the linear one: never worse under the same limits
    assert float(rows[1]["objective_optimal"]) <= float(rows[0]["objective_optimal"]) * (1 + 1e-3)
    for r in rows:  # checked on 2 unseen seeds
        assert r["validation_improvement_min_pct"] != "" and r["validation_seeds_exceeding"] != ""


@pytest.mark.parametrize("extra,needle", [
    ('design = ["b2"]\n', "give the design variables once"),
    ('statistic = "stationary"\n', "validate applies to the record statistic only"),
])
def test_design_vary_rules(tmp_path, extra, needle):
    from qcar.optimizer.study import load_study

    import qcar

    text = STUDY.replace('validate = 2\n', 'validate = 2\n' + extra)
    if "stationary" in extra:  # linear designs (a nonlinear car has no stationary statistic)
        text = text.replace('method = "shooting"\n', '').replace('["b2", "b2_rebound", "k2"]', '["b1", "k2"]')
    (tmp_path / "s.toml").write_text(text)
    with pytest.raises(qcar.UsageError, match=needle):
        load_study(tmp_path / "s.toml")
