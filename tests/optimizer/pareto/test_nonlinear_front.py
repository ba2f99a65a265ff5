"""A trade-off front of a nonlinear car: the same driver and verification, the elements' design
variables in pareto.csv."""
import csv


def test_front_of_a_dual_rate_car_is_verified_and_names_the_rebound_rate(cli, tmp_path):
    from conftest import problem_of

    out = tmp_path / "p"
    code, _, err = cli("pareto", "--design", "b2,b2_rebound,k2", "--tradeoff", "susp_defl", "--points", "2",
                       "--duration", "0.5", "--lead-in", "0.3", "--quiet", "--out", out)
    assert code == 0, err
    rows = list(csv.DictReader((out / "pareto.csv").open()))
    assert len(rows) == 2 and all(r["status"] == "optimal" for r in rows)
    assert all(r["b2_rebound"] for r in rows)
    # each point's objective is the exact nonlinear simulator's at its design
    prob = problem_of(scenario={"duration_s": 0.5, "lead_in_s": 0.3}, design=("b2", "b2_rebound", "k2"))
    for r in rows:
        design = {n: float(r[n]) for n in ("b2", "b2_rebound", "k2")}
        exact = prob.evaluate(design)
        assert abs(exact["wrms"] / float(r["objective"]) - 1) < 1e-8
        assert exact["susp_defl"] <= float(r["tradeoff_limit"]) * (1 + 1e-3)
