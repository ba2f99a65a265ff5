"""The collocation transcription against independent references.

* Radau coefficients against the textbook Radau IIA points and weights, and
  exactness on polynomials;
* the collocation trajectory of the nominal design against the exact LTI
  simulator at the collocation times;
* the transcription's objective and constraint values at the nominal design
  against the exact simulator's.
"""
import math

import numpy as np
import pytest
from conftest import problem_of
from qcar.models import weighting
from qcar.models.linear import simulate
from qcar.models.scenario import Scenario
from qcar.optimizer.collocation import Grid, Transcription, radau_coefficients
from scipy.interpolate import CubicSpline


def test_radau_degree_3_points_and_weights_are_the_textbook_ones():
    tau, _, _, b = radau_coefficients(3)
    s6 = math.sqrt(6.0)
    np.testing.assert_allclose(tau, [0.0, (4 - s6) / 10, (4 + s6) / 10, 1.0], atol=1e-14)
    np.testing.assert_allclose(b, [0.0, (16 - s6) / 36, (16 + s6) / 36, 1 / 9], atol=1e-14)


@pytest.mark.parametrize("d", [1, 2, 3, 4, 5])
def test_radau_derivative_and_end_value_are_exact_on_polynomials(d):
    tau, c, dvec, _ = radau_coefficients(d)
    assert tau[0] == 0.0 and tau[-1] == pytest.approx(1.0) and np.all(np.diff(tau) > 0)
    rng = np.random.default_rng(d)
    for deg in range(d + 1):  # interpolation, derivative and end value: exact up to degree d
        p = np.poly1d(rng.normal(size=deg + 1))
        vals = p(tau)
        np.testing.assert_allclose(vals @ c, np.polyder(p)(tau), atol=1e-10)
        assert vals @ dvec == pytest.approx(p(1.0), abs=1e-12)


@pytest.mark.parametrize("d", [
    1, 2, 3, 4, 5])
def test_radau_quadrature_over_the_collocation_points_is_exact_to_degree_2d_minus_2(d):
    # the transcription integrates with B[1:] on the collocation points tau[1:] only
    tau, _, _, b = radau_coefficients(d)
    rng = np.random.default_rng(10 + d)
    for deg in range(2 * d - 1):
        p = np.poly1d(rng.normal(size=deg + 1))
        assert b[1:] @ p(tau[1:]) == pytest.approx(np.polyint(p)(1.0), abs=1e-12), deg
    # and not beyond: t^(2d-1) is not integrated exactly
    assert abs(b[1:] @ tau[1:] ** (2 * d - 1) - 1 / (2 * d)) > 1e-6


@pytest.fixture(scope="module")
def short_problem():
    sc = Scenario(duration_s=1.0, lead_in_s=0.5)
    prob = problem_of(scenario=sc)
    tr = Transcription(prob, Grid(intervals_per_s=100))
    return prob, tr


def test_nominal_collocation_trajectory_matches_the_exact_simulator(short_problem):
    prob, tr = short_problem
    x = tr._trajectory(np.array([prob.base[n] for n in prob.design]) / tr.scale_p)
    t = tr.t.reshape(-1)
    m = t >= 0
    sim = simulate(prob.model, prob.base, prob.scenario)
    names = ["seat_disp", "body_disp", "wheel_disp", "seat_vel", "body_vel", "wheel_vel"]
    for i, name in enumerate(names):
        ref = CubicSpline(sim.t, sim.signals[name][0])(t[m])
        err = np.abs(x[i, m] - ref).max() / np.abs(ref).max()
        assert err < 0.01, (name, err)
    # the Wk filter states: weighted seat acceleration at the collocation points
    p = prob.base
    q, v = x[:3, m], x[3:6, m]
    a_seat = -(p["k1"] * (q[0] - q[1]) + p["b1"] * (v[0] - v[1])) / p["mp"]
    _, _, cf, df = weighting.statespace("wk")
    a_w = cf @ x[6:6 + len(cf), m] + df * a_seat
    ref = CubicSpline(sim.t, sim.signals["seat_wacc"][0])(t[m])
    assert np.abs(a_w - ref).max() / np.abs(ref).max() < 0.02


def test_transcription_measures_of_the_nominal_design_match_the_simulator(short_problem):
    prob, tr = short_problem
    meas = tr.measure(tr.w_nominal)
    exact = prob.evaluate({})
    assert meas["wrms"] == pytest.approx(exact["wrms"], rel=0.01)
    for c in ("susp_defl", "seat_defl", "tire_load"):
        # peaks at collocation points can only miss the true peak slightly
        assert meas[c] == pytest.approx(exact[c], rel=0.02), c


def test_only_the_solver_of_the_first_solve_is_built_and_it_changes_no_number(short_problem):
    prob, cold = short_problem
    started = Transcription(prob, Grid(intervals_per_s=100), first="started")
    # the initial guesses come from the first solver's constraint Jacobian, whichever it is
    np.testing.assert_array_equal(started.w_nominal, cold.w_nominal)
    assert set(started._solvers) == {"started"}
    sol = started.solve(dict(prob.limits), start=started.guess(prob.base))
    assert "cold" not in started._solvers  # a re-centring solve is warm; nothing cold is built
    ref = cold.solve(dict(prob.limits), start=cold.guess(prob.base))
    assert sol.iterations == ref.iterations and sol.objective == ref.objective
    with pytest.raises(ValueError, match="first"):
        Transcription(prob, Grid(intervals_per_s=100), first="hot")
    built = started._solvers["started"]
    started.prepare("started", "cold")  # built now (a sweep does this before its workers fork)
    assert set(started._solvers) >= {"started", "cold"} and started._solvers["started"] is built


def test_the_driver_builds_one_solver_for_a_started_run():
    from qcar.optimizer.driver import optimize

    prob = problem_of(scenario=Scenario(duration_s=1.0, lead_in_s=0.5))
    res = optimize(prob, grid=Grid(intervals_per_s=100), starts=1)
    assert res.ok
    assert set(res.transcription._solvers) <= {"started", "warm"}  # warm: re-centring, back-off
