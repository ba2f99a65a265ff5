"""One verification path: :func:`optimizer.driver.verify_batch` judges a batch of designs
exactly as one-by-one verification does, and never calls a design beyond a limit optimal."""
from __future__ import annotations

import math

import pytest
from qcar.optimizer.driver import OPTIMUM_OF, TOLERANCE, classify, verify, verify_batch
from qcar.optimizer.problem import resolve
from qcar.optimizer.solution import Solution
from qcar.optimizer.spec import ProblemSpec

SHORT_SC = {"duration_s": 0.5, "lead_in_s": 0.2}


@pytest.fixture(scope="module")
def problem():
    return resolve(ProblemSpec(scenario=dict(SHORT_SC)))


def _solution(problem, scale: float, success: bool = True) -> Solution:
    """The nominal design with every design variable scaled, as a converged solve left it."""
    values = {n: float(problem.base[n]) * scale for n in problem.design}
    lo_hi = [problem.bounds[n] for n in problem.design]
    values = {n: min(max(v, lo), hi) for (n, v), (lo, hi) in zip(values.items(), lo_hi)}
    return Solution(success=success, status="Solve_Succeeded" if success else "Maximum_Iterations_Exceeded",
                    values=values, measures={}, objective=math.nan, iterations=3, wall_s=0.0)


def test_a_batch_verifies_each_design_as_one_by_one(problem):
    sols = [_solution(problem, s) for s in (0.8, 1.0, 1.25)] + [_solution(problem, 1.1, success=False)]
    # each design held to its own limits: the nominal design's values, a little tighter or looser
    own = [{c: problem.nominal[c] * f for c in problem.limits} for f in (0.97, 1.0, 1.05, 1.0)]
    batch = verify_batch(problem, sols, own)
    assert len(batch) == len(sols)
    for sol, lim, b in zip(sols, own, batch):
        alone = verify(problem.with_limits(lim), sol, compare_nominal=False)
        assert b.status == alone.status and b.message == alone.message
        assert b.resim.keys() == alone.resim.keys()
        for k, v in alone.resim.items():
            assert b.resim[k] == pytest.approx(v, rel=1e-9, abs=1e-15)
        assert b.objective_resim == pytest.approx(alone.objective_resim, rel=1e-9)
        assert b.active == alone.active
        assert b.limits == lim
        assert b.margins == pytest.approx({c: 1.0 - b.resim[c] / v for c, v in lim.items()})
        assert b.simulation is not None and b.simulation.n_designs == 1
        assert b.metrics  # the batch's record metrics, for the fronts' files
    assert batch[3].status != "optimal"  # the unconverged solve is never optimal


def test_measured_designs_are_not_simulated_again(problem):
    sol = _solution(problem, 1.0)
    first = verify_batch(problem, [sol])[0]
    again = verify_batch(problem, [sol], resim=[first.resim], metrics=[first.metrics])[0]
    assert again.simulation is None  # nothing simulated: the caller's measures are judged
    assert (again.status, again.message, again.resim) == (first.status, first.message, first.resim)


@pytest.mark.parametrize("excess", [1.2 * TOLERANCE, 0.01, 0.3])
def test_a_design_beyond_a_limit_by_more_than_the_tolerance_is_never_optimal(problem, excess):
    sol = _solution(problem, 1.0)
    resim = verify_batch(problem, [sol])[0].resim
    for c in problem.limits:
        # the limit set so that the exact value exceeds it by ``excess``
        lim = {k: resim[k] * 1.5 for k in problem.limits}
        lim[c] = resim[c] / (1.0 + excess)
        res = verify_batch(problem, [sol], [lim])[0]
        assert res.status == "failed" and not res.ok
        assert c in res.message and "violates" in res.message
        assert res.margins[c] < -TOLERANCE


def test_within_the_tolerance_is_optimal(problem):
    sol = _solution(problem, 1.0)
    resim = verify_batch(problem, [sol])[0].resim
    lim = {k: resim[k] / (1.0 + 0.5 * TOLERANCE) for k in problem.limits}  # 0.05 % over: accepted
    assert verify_batch(problem, [sol], [lim])[0].status == "optimal"


def test_the_message_names_the_method_that_found_the_optimum():
    args = (True, "Solve_Succeeded", {"tire_load": 1.1}, {"tire_load": 1.0})
    assert "the collocation optimum violates tire_load" in classify(*args)[1]
    assert "the SLSQP optimum violates tire_load" in classify(*args, optimum=OPTIMUM_OF["shooting"])[1]
