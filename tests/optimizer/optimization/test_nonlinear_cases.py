"""Load cases of a nonlinear car: one collocation NLP over every case, its start-state models
re-centred at the solution, verified on the exact nonlinear simulator."""
import pytest
from conftest import problem_of

SC = {"duration_s": 1.0, "lead_in_s": 0.5}
CASES = [{"speed_kmh": 40.0}, {"speed_kmh": 60.0}]


@pytest.mark.slow  # 30 s: two load-case NLPs
def test_load_cases_of_a_dual_rate_car_verify_and_beat_the_linear_car():
    from qcar.optimizer.optimization.driver import optimize

    dual = optimize(problem_of(scenario=SC, design=("b2", "b2_rebound", "k2"), scenarios=CASES))
    linear = optimize(problem_of(scenario=SC, design=("b2", "k2"), scenarios=CASES))
    assert dual.status == linear.status == "optimal"
    for case in dual.cases:  # every case's limits hold on the exact re-simulation (0.1 % rule)
        for c in case["constraints"]:
            assert c["optimal"] <= c["limit"] * (1 + 1e-3), (case["name"], c["name"])
    # each case's exact value at the design
    for lc, case in zip(CASES, dual.cases):
        prob = problem_of(scenario={**SC, **lc}, design=("b2", "b2_rebound", "k2"))
        assert prob.evaluate(dual.solution.values)["wrms"] == pytest.approx(case["objective"]["optimal"],
                                                                            rel=1e-9)
    assert dual.objective_resim <= linear.objective_resim * (1 + 1e-3)
