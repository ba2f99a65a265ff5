"""The collocation NLP without a lead-in grid: the start state at t = 0 as a
model of the design (optimizer.start_state), checked against independent
references: ``scipy.signal.lsim`` of the vehicle plus the Wk cascade over the
lead-in (the exact lead-in), on several designs and seeds, and the exact
simulator's own vehicle states at t = 0.
"""
import numpy as np
import pytest
from conftest import problem_of
from qcar.models import Scenario, weighting
from qcar.models.linear import simulate
from qcar.optimizer.start_state import RADIUS, STEP, StartModel, lead_in_states
from scipy.signal import lsim

DESIGN = ("b1", "b2", "k1", "k2")


def _problem(seed=1, road="iso8608:C", lead=5.0):
    return problem_of(scenario=Scenario(seed=seed, road=road, lead_in_s=lead, duration_s=1.0))


def _lsim_start(prob, vals):
    """State at t = 0 by scipy.signal.lsim (matrix exponential, linear input between samples)
    of the series connection vehicle -> Wk cascade over the lead-in."""
    sc = prob.scenario
    ss = prob.model.matrices(prob.params_for(vals), ("seat_acc",))
    u = sc.road_samples()[:sc.lead_steps + 1]
    t = sc.dt * np.arange(u.size)
    z0, v0 = sc.start_road()
    n = prob.model.nstates
    af, bf, _, _ = weighting.statespace("wk")
    nf = af.shape[0]
    a, c_acc = ss.A[0], ss.C[0, 0]
    big = np.block([[a, np.zeros((n, nf))], [np.outer(bf, c_acc), af]])
    # inputs: road height and road velocity (the sampled slope; zero weight without a tyre damper)
    b = np.block([[ss.B0[0][:, None], ss.B1[0][:, None]],
                  [bf[:, None] * ss.D0[0, 0], bf[:, None] * ss.D1[0, 0]]])
    x0 = np.zeros(n + nf)
    x0[:prob.model.ndof] = z0
    x0[prob.model.ndof:n] = v0
    slope = np.gradient(u, sc.dt)
    _, _, x = lsim((big, b, np.eye(n + nf), np.zeros((n + nf, 2))), np.column_stack([u, slope]), t, X0=x0)
    return x[-1]


@pytest.mark.parametrize("seed", [1, 2, 5])
@pytest.mark.parametrize("scale", [(1, 1, 1, 1), (0.5, 2, 0.7, 1.6), (1.9, 0.6, 1.8, 0.55)])
def test_exact_start_state_equals_lsim_over_the_lead_in(seed, scale):
    prob = _problem(seed)
    vals = {n: prob.base[n] * s for n, s in zip(DESIGN, scale)}
    ours = lead_in_states(prob, {n: np.array([v]) for n, v in vals.items()})[0]
    ref = _lsim_start(prob, vals)
    assert np.max(np.abs(ours - ref) / np.maximum(np.abs(ref), 1e-3 * np.abs(ref).max())) < 1e-6


def test_vehicle_part_equals_the_simulator_at_t0():
    prob = _problem(3)
    sim = simulate(prob.model, prob.base, prob.scenario)
    x = lead_in_states(prob, {n: np.array([prob.base[n]]) for n in DESIGN})[0]
    bodies = prob.model.bodies
    assert np.allclose(x[:len(bodies)], [sim.signals[f"{b}_disp"][0, 0] for b in bodies],
                       rtol=1e-9, atol=1e-12)
    assert np.allclose(x[len(bodies):2 * len(bodies)], [sim.signals[f"{b}_vel"][0, 0] for b in bodies],
                       rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("seed", [1, 4, 9])
@pytest.mark.parametrize("centre", [(1, 1, 1, 1), (0.94, 1.05, 0.93, 0.98), (0.5, 2.0, 1.4, 0.6)])
def test_model_within_the_radius_matches_the_exact_lead_in(seed, centre):
    """The bound documented in optimizer.start_state: within RADIUS of its centre the
    model's error is below 1e-3 of the state's spread over +-30 % designs."""
    prob = _problem(seed)
    scale = np.array([prob.base[n] for n in DESIGN])
    sm = StartModel(prob, scale)
    c = np.array(centre, dtype=float)
    params = sm.fit(c)
    rng = np.random.default_rng(seed)
    near = c + rng.uniform(-RADIUS, RADIUS, (12, 4))
    far = c * rng.uniform(0.7, 1.3, (40, 4))
    exact_near = np.array([_lsim_start(prob, dict(zip(DESIGN, t * scale))) for t in near[:3]])
    batch = lead_in_states(prob, {n: near[:, i] * scale[i] for i, n in enumerate(DESIGN)})
    assert np.allclose(batch[:3], exact_near, rtol=1e-6, atol=1e-9 * np.abs(exact_near).max())
    spread = lead_in_states(prob, {n: far[:, i] * scale[i] for i, n in enumerate(DESIGN)}).std(axis=0)
    model = np.array([sm.evaluate(t, params, batch.shape[1]) for t in near])
    assert np.max(np.abs(model - batch) / spread) < 1e-3
    # at the centre the model is the exact state
    assert np.allclose(sm.evaluate(c, params, batch.shape[1]), lead_in_states(
        prob, {n: np.array([c[i] * scale[i]]) for i, n in enumerate(DESIGN)})[0], rtol=1e-12, atol=0)


def test_a_frozen_nominal_start_would_be_wrong():
    """Why the start state must follow the design: it changes by far more than the model's error."""
    prob = _problem(1)
    scale = np.array([prob.base[n] for n in DESIGN])
    x_nom = lead_in_states(prob, {n: np.array([scale[i]]) for i, n in enumerate(DESIGN)})[0]
    x_opt = lead_in_states(prob, {n: np.array([s * scale[i]]) for i, (n, s)
                                  in enumerate(zip(DESIGN, (0.94, 1.05, 0.93, 0.98)))})[0]
    assert np.max(np.abs(x_opt - x_nom) / np.abs(x_nom).max()) > 1e-2


def test_centre_keeps_the_stencil_physical():
    prob = _problem(1)
    sm = StartModel(prob, np.array([prob.base[n] for n in DESIGN]))
    assert np.all(sm.centre(np.array([0.0, 1.0, 0.001, 2.0])) >= STEP)


def test_transcription_start_and_solve_are_independent_of_earlier_solves():
    from qcar.optimizer.collocation import Grid, Transcription

    prob = _problem(2)
    tr = Transcription(prob, Grid(intervals_per_s=100))  # coarser than the default: three solves
    assert tr.k_lead == 0 and tr.k == 100
    lim = {c: v * 1.02 for c, v in prob.limits.items()}
    first = tr.solve(lim)
    tr.solve({c: v * 1.3 for c, v in prob.limits.items()})
    again = tr.solve(lim)
    assert first.success and again.success
    assert np.array_equal(first.w, again.w)
    # the solution lies within the radius of the model's final centre
    assert np.max(np.abs(tr.theta_of(first.w) - tr.last_centre)) <= RADIUS
