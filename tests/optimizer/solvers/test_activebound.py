"""The clairvoyant active bound against what its code did not write.

The references: an independent integrator (``solve_ivp`` of the quarter car written out
here from the paper's equations, not from ``models/vehicle.py``), a causal sky-hook force
law clipped to the same limit (simulated with ``solve_ivp``), the passive car (a force
limit of 0), and the bound itself from another start (the problem is convex).
"""
from __future__ import annotations

import numpy as np
import pytest
from conftest import problem_of
from qcar.models import weighting
from qcar.models.linear import simulate
from qcar.models.vehicle import SEAT3
from qcar.optimizer.formulation.objectives import OBJECTIVES, measure_simulation
from qcar.optimizer.formulation.problem import MEASURES
from qcar.optimizer.optimization.bound import active_bound
from qcar.optimizer.solvers.activebound import BoundTranscription
from qcar.optimizer.solvers.collocation import Grid
from qcar.optimizer.solvers.solution import ACTIVE_RTOL
from scipy.integrate import solve_ivp

#: A short record (1 s, 0.5 s lead-in) on a coarser grid: the checks do not depend on its size.
SCENARIO = {"duration_s": 1.0, "lead_in_s": 0.5}
GRID = Grid(intervals_per_s=100.0)
#: Loose limits, so that a causal sky-hook law meets them too and the comparison is fair.
LOOSE = {"susp_defl": 0.05, "seat_defl": 0.03, "tire_load": 2.0}
FMAX = 600.0


def _seat3_rhs(p, road, force_of):
    """x' of the 3-DOF car with an actuator force d (-d on the body, +d on the wheel), from
    eqs. (1)-(3) with the tyre's physical sign; ``road(t)`` the road height, ``force_of(t, x)``."""
    def f(t, x):
        x1, x2, x3, v1, v2, v3 = x
        d = force_of(t, x)
        fs = p["k1"] * (x1 - x2) + p["b1"] * (v1 - v2)
        fu = p["k2"] * (x2 - x3) + p["b2"] * (v2 - v3) + d
        ft = p["kt"] * (x3 - road(t))
        return [v1, v2, v3, -fs / p["mp"], (fs - fu) / p["ms"], (fu - ft) / p["mu"]]
    return f


def _independent(problem, force_of, t_all):
    """Seat acceleration, suspension deflection, body and wheel velocity on ``t_all`` by LSODA."""
    sc, p = problem.scenario, dict(SEAT3.nominal)
    u = sc.road_samples()
    road = lambda t: np.interp(t, t_all, u)  # noqa: E731 - the simulator's first-order hold
    z0, v0 = sc.start_road()
    rhs = _seat3_rhs(p, road, force_of)
    sol = solve_ivp(rhs, (t_all[0], t_all[-1]), [z0] * 3 + [v0] * 3, t_eval=t_all, method="LSODA",
                    rtol=1e-11, atol=1e-13, max_step=sc.dt)
    acc = np.array([rhs(t, x) for t, x in zip(sol.t, sol.y.T)])[:, 3]
    return acc, sol.y


@pytest.fixture(scope="module")
def loose():
    """The loosely limited problem on the short record and its NLP (built for FMAX)."""
    prob = problem_of(scenario=SCENARIO, limits=LOOSE)
    return prob, BoundTranscription(prob, FMAX, GRID)


@pytest.fixture(scope="module")
def bounds(loose):
    """The verified bound at 0, 200 and FMAX N."""
    prob, tr = loose
    return {fm: active_bound(prob, fm, grid=GRID, transcription=tr) for fm in (0.0, 200.0, FMAX)}


def test_a_force_is_stepped_exactly_like_an_independent_integrator():
    prob = problem_of(scenario=SCENARIO)
    sc = prob.scenario
    t_all = sc.grid()
    force = 400.0 * np.sin(2 * np.pi * 3.0 * t_all) + 150.0 * np.cos(2 * np.pi * 11.0 * t_all)
    sim = simulate(SEAT3, None, sc, force=force)
    acc, y = _independent(prob, lambda t, x: np.interp(t, t_all, force), t_all)
    lead = sc.lead_steps
    scale = np.abs(acc[lead:]).max()
    assert np.abs(sim.signals["seat_acc"][0] - acc[lead:]).max() < 1e-6 * scale
    assert np.abs(sim.signals["susp_defl"][0] - (y[1] - y[2])[lead:]).max() < 1e-6 * np.abs(y[1] - y[2]).max()
    assert np.array_equal(sim.signals["actuator_force"][0], force[lead:])
    # and a force of zero is the passive car, bit for bit
    zero = simulate(SEAT3, None, sc, force=np.zeros_like(t_all))
    passive = simulate(SEAT3, None, sc)
    assert all(np.array_equal(zero.signals[k], passive.signals[k]) for k in passive.signals)


def test_the_bound_of_the_linear_car_is_a_qp(loose):
    _, tr = loose
    assert tr.qp  # one mean-square objective: quadratic, every constraint linear
    assert tr.k_lead == 50 and tr.k_eval == 100  # the lead-in is on the grid


def test_no_force_is_the_passive_car(bounds, loose):
    prob, _ = loose
    res = bounds[0.0]
    assert res.status == "optimal"
    passive = simulate(SEAT3, None, prob.scenario)  # today's simulate, nothing of the bound
    aw = OBJECTIVES["wrms"].from_samples(passive.signals["seat_wacc"][0], prob.scenario.dt)
    assert res.objective_resim == pytest.approx(aw, rel=1e-12)
    assert res.control["force_peak"] == 0.0 and res.control["energy_net_J"] == 0.0


def test_the_bound_is_resimulated_from_its_force_and_holds_its_limits(bounds, loose):
    prob, _ = loose
    res = bounds[FMAX]
    assert res.status == "optimal"
    sc = prob.scenario
    t_all = sc.grid()
    # the force samples reported, held linear between samples, through the independent integrator
    lead_force = np.interp(t_all, res.transcription.nodes_t, _nodes(res))
    assert np.array_equal(lead_force[sc.lead_steps:], res.simulation.signals["actuator_force"][0])
    acc, y = _independent(prob, lambda t, x: np.interp(t, t_all, lead_force), t_all)
    wacc = weighting.apply(acc[None, :], sc.dt, "wk", sc.lead_in_s)[0, sc.lead_steps:]
    aw = OBJECTIVES["wrms"].from_samples(wacc, sc.dt)
    assert res.objective_resim == pytest.approx(aw, rel=1e-6)
    assert np.abs(lead_force).max() <= FMAX * (1 + 1e-9)
    for c, lim in res.limits.items():
        assert res.resim[c] <= lim * (1 + ACTIVE_RTOL)
    assert np.abs(y[1] - y[2])[sc.lead_steps:].max() <= res.limits["susp_defl"] * (1 + ACTIVE_RTOL)


def _nodes(res):
    """The force at the NLP's interval ends of a result."""
    tr = res.transcription
    return tr._forces_of(res.solution.w) * tr.force_scale


def test_the_bound_beats_a_clipped_sky_hook_of_the_same_force(bounds, loose):
    prob, _ = loose
    sc, p = prob.scenario, SEAT3.nominal
    c_sky = 2500.0

    def skyhook(t, x):  # sky-hook's equivalent active force on the passive car, clipped
        v2, v3 = x[4], x[5]
        return float(np.clip(c_sky * v2 - p["b2"] * (v2 - v3), -FMAX, FMAX))

    acc, y = _independent(prob, skyhook, sc.grid())
    lead = sc.lead_steps
    wacc = weighting.apply(acc[None, :], sc.dt, "wk", sc.lead_in_s)[0, lead:]
    aw_sky = OBJECTIVES["wrms"].from_samples(wacc, sc.dt)
    assert np.abs(y[1] - y[2])[lead:].max() <= LOOSE["susp_defl"]  # the sky-hook meets the limits too
    assert aw_sky < bounds[0.0].objective_resim  # and is a real improvement on the passive car
    assert bounds[FMAX].objective_resim <= aw_sky


def test_the_bound_falls_as_the_force_limit_rises(bounds):
    aw = [bounds[fm].objective_resim for fm in (0.0, 200.0, FMAX)]
    assert aw[0] > aw[1] > aw[2]
    assert all(bounds[fm].status == "optimal" for fm in bounds)


def test_two_starts_give_the_same_bound(bounds, loose):
    prob, tr = loose
    rng = np.random.default_rng(5)
    start = rng.uniform(-FMAX, FMAX, tr.k + 1)  # far from the passive start
    other = active_bound(prob, FMAX, grid=GRID, transcription=tr, start=start)
    assert other.status == "optimal"
    assert other.objective_resim == pytest.approx(bounds[FMAX].objective_resim, rel=1e-3)


def test_a_rate_limit_holds_and_costs_comfort(bounds, loose):
    prob, tr = loose
    rate = 20_000.0
    res = active_bound(prob, FMAX, rate, grid=GRID, transcription=tr)
    assert res.status == "optimal"
    slopes = np.diff(_nodes(res)) / tr.hk
    assert np.abs(slopes).max() <= rate * (1 + 1e-6)
    assert res.objective_resim >= bounds[FMAX].objective_resim * (1 - 1e-6)
    assert res.control["parameters"] == {"force_max": FMAX, "rate_max": rate}


def test_power_and_energy_follow_their_definitions(bounds):
    res = bounds[FMAX]
    sim = res.simulation
    d = sim.signals["actuator_force"][0]
    v = sim.signals["body_vel"][0] - sim.signals["wheel_vel"][0]
    p = -d * v
    dt = sim.scenario.dt
    assert res.control["energy_net_J"] == pytest.approx(np.trapezoid(p, dx=dt), rel=1e-9)
    assert res.control["energy_supplied_J"] == pytest.approx(np.trapezoid(np.maximum(p, 0), dx=dt), rel=1e-9)
    assert res.control["force_rms"] == pytest.approx(np.sqrt(np.trapezoid(d ** 2, dx=dt) / 1.0), rel=1e-9)
    assert res.control["power_mean"] == pytest.approx(res.control["energy_net_J"] / 1.0, rel=1e-12)
    assert measure_simulation(sim, MEASURES)["wrms"] == res.objective_resim


def test_the_bound_beats_a_saturated_lqr_of_the_same_force(bounds, loose):
    from qcar.models import control
    from qcar.models.nonlinear import simulate as simulate_controlled

    prob, _ = loose
    law = control.parse(f"lqr:force_max={FMAX:g}")  # the law's default weights, saturated at FMAX
    sim = simulate_controlled(SEAT3, {}, prob.scenario, control=law)
    assert np.abs(sim.signals["actuator_force"][0]).max() <= FMAX * (1 + 1e-9)
    aw_lqr = OBJECTIVES["wrms"].from_samples(sim.signals["seat_wacc"][0], prob.scenario.dt)
    load = SEAT3.static_wheel_load(SEAT3.nominal)
    assert np.abs(sim.signals["susp_defl"][0]).max() <= LOOSE["susp_defl"]  # its limits hold too
    assert np.abs(sim.signals["seat_defl"][0]).max() <= LOOSE["seat_defl"]
    assert np.abs(sim.signals["tire_force"][0]).max() / load <= LOOSE["tire_load"]
    assert aw_lqr < bounds[0.0].objective_resim  # a real controller, better than the passive car
    assert bounds[FMAX].objective_resim <= aw_lqr
