"""Optimising a nonlinear car: collocation with smoothed switches, shooting over the event-located
exact simulator, the global phase, and the verification on the exact simulator.

The references are what the transcription did not write: the exact nonlinear simulator (checked
against solve_ivp in tests/models), SLSQP from several starts over it, and the linear car's own
optimum (a dual-rate damper with ``b2_rebound = b2`` is the linear car).
"""
import numpy as np
import pytest
from conftest import problem_of

SHORT = {"duration_s": 1.0, "lead_in_s": 0.5}
DUAL = ("b2", "b2_rebound", "k2")


def test_smoothed_collocation_matches_the_exact_simulator_at_fixed_designs():
    from qcar.optimizer.solvers.methods import make_method

    prob = problem_of(scenario=SHORT, design=DUAL)
    m = make_method("collocation", prob)
    for design in ({"b2": 1550.0, "b2_rebound": 1550.0, "k2": 24000.0},
                   {"b2": 900.0, "b2_rebound": 3000.0, "k2": 24000.0},
                   {"b2": 2500.0, "b2_rebound": 800.0, "k2": 30000.0}):
        colloc = m.measure(m.guess(design))
        exact = prob.evaluate(design)
        # the weighted r.m.s. is an integral: the smoothing and the kinks cost little
        assert colloc["wrms"] == pytest.approx(exact["wrms"], rel=5e-4), design
        # peaks are read at the collocation points, through smoothed switches: within 0.5 %
        for c in ("susp_defl", "seat_defl", "tire_load"):
            assert colloc[c] == pytest.approx(exact[c], rel=5e-3), (design, c)


def test_dual_rate_optimum_is_verified_and_no_worse_than_the_linear_one_or_slsqp():
    from qcar.optimizer.optimization.driver import optimize

    linear = optimize(problem_of(scenario=SHORT, design=("b2", "k2")), method="collocation")
    assert linear.status == "optimal"
    # the same limits (the nominal design's own peaks: the dual-rate car starts as the linear one)
    prob = problem_of(scenario=SHORT, design=DUAL)
    assert prob.limits == pytest.approx({c: linear.problem.limits[c] for c in prob.limits}, rel=1e-12)
    run = optimize(prob, method="collocation")
    assert run.status == "optimal"
    # verified: the reported measures are the exact simulator's, and every limit holds to 0.1 %
    exact = prob.evaluate(run.solution.values)
    assert run.objective_resim == pytest.approx(exact["wrms"], rel=1e-12)
    for c, lim in prob.limits.items():
        assert exact[c] <= lim * (1 + 1e-3), c
    # the linear car is a special case of the dual-rate one
    assert run.objective_resim <= linear.objective_resim * (1 + 1e-3)
    # SLSQP from 8 starts over the exact nonlinear simulator finds nothing better
    shooting = optimize(prob, method="shooting", starts=8)
    assert shooting.status == "optimal"
    assert run.objective_resim <= shooting.objective_resim * (1 + 1e-3)


def test_a_rebound_rate_equal_to_the_compression_rate_reproduces_the_linear_optimum():
    from qcar.optimizer.optimization.driver import optimize

    design = ("b1", "k1", "k2")
    nl_prob = problem_of(scenario=SHORT, design=design, parameters={"b2_rebound": 1550.0})
    assert nl_prob.nonlinear
    nl = optimize(nl_prob, method="collocation", global_phase=False)
    lin = optimize(problem_of(scenario=SHORT, design=design), method="collocation", global_phase=False)
    assert nl.status == lin.status == "optimal"
    assert nl.objective_resim == pytest.approx(lin.objective_resim, rel=1e-6)
    for n in design:
        assert nl.solution.values[n] == pytest.approx(lin.solution.values[n], rel=1e-5), n


def test_nonlinear_design_variables_get_the_default_boxes():
    prob = problem_of(scenario=SHORT, design=("b1_rebound", "b2_rebound", "stop_gap_compression",
                                              "stop_k"),
                      parameters={"b2": 1200.0, "stop_gap_compression": 0.02, "stop_k": 1e5})
    assert prob.bounds["b2_rebound"] == pytest.approx((600.0, 2400.0))  # the compression rate's box
    assert prob.bounds["b1_rebound"] == pytest.approx((425.0, 1700.0))
    assert prob.bounds["stop_gap_compression"] == pytest.approx((0.005, 0.1))
    assert prob.bounds["stop_k"] == pytest.approx((1e4, 1e6))
    assert prob.base["b2_rebound"] == 1200.0  # starts as the linear car


@pytest.mark.parametrize("design,params,needle", [
    (("b2", "tire_lift_off"), {}, "tire_lift_off is not a design variable"),
    (("arm_length",), {"arm_length": 0.4}, "arm_length is not a design variable"),
    (("stop_k",), {}, "needs a fitted bump stop"),
    (("curve_rebound_scale",), {}, "needs a damper curve"),
    (("b2_rebound",), {"damper_curve": [(-1.0, -1000.0), (0.0, 0.0), (1.0, 3000.0)]},
     "b2_rebound is not a design variable with a damper curve"),
    (("b2",), {"damper_curve": [(-1.0, -1000.0), (0.0, 0.0), (1.0, 3000.0)]},
     "b2 is not a design variable with a damper curve"),
])
def test_design_rules_of_nonlinear_elements(design, params, needle):
    import qcar

    with pytest.raises(qcar.UsageError, match=needle):
        problem_of(scenario=SHORT, design=design, parameters=params)


def test_stationary_statistic_of_a_nonlinear_car_is_refused(cli, tmp_path):
    code, out, err = cli("optimize", "--statistic", "stationary", "--design", "b2,b2_rebound",
                         "--quiet", "--out", tmp_path / "o")
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and "needs a linear car" in err
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_default_scenario_dual_rate_optimum():
    """The acceptance run: ``qcar optimize --design b1,b2,b2_rebound,k1,k2`` on the default
    scenario against SLSQP from 8 starts and the linear optimum under the same limits."""
    from qcar.optimizer.optimization.driver import optimize

    prob = problem_of(design=("b1", "b2", "b2_rebound", "k1", "k2"))
    run = optimize(prob, method="collocation")
    assert run.status == "optimal"
    exact = prob.evaluate(run.solution.values)
    for c, lim in prob.limits.items():
        assert exact[c] <= lim * (1 + 1e-3), c
    shooting = optimize(prob, method="shooting", starts=8)
    assert run.objective_resim <= shooting.objective_resim * (1 + 1e-3)
    linear = optimize(problem_of(design=("b1", "b2", "k1", "k2")), method="collocation")
    assert run.objective_resim <= linear.objective_resim * (1 + 1e-3)
    assert np.isfinite(run.objective_resim)


# ------------------------------------------------------------------ tyre lift-off
BUMP = {"road": "bump:h=0.05,l=0.5", "duration_s": 2.0, "lead_in_s": 0.5}
LIFT = {"tire_lift_off": 1.0}


def test_airborne_time_is_measured_exactly_and_the_lift_off_limit_does_not_apply():
    from qcar.models.nonlinear import simulate

    prob = problem_of(scenario=BUMP, design=DUAL, parameters=LIFT)
    assert "lift_off" not in prob.limits  # the linear car's one-sided hard limit is not added
    sim = simulate(prob.model, prob.base, prob.scenario)
    # the exact value: the located events' total time off the road (a 5 cm bump lifts it off)
    exact = float(sim.counts["tire"]["airborne_s"][0])
    assert prob.nominal["airborne_time"] == pytest.approx(exact, rel=1e-12)
    # and the samples agree with it to a sample step
    contact = sim.signals["tire_contact"][0]
    assert abs((1 - contact).sum() * prob.scenario.dt - prob.nominal["airborne_time"]) <= 3 * prob.scenario.dt
    assert prob.nominal["airborne_time"] > 0.02


@pytest.mark.parametrize("limits,params,needle", [
    ({"lift_off": 0.9}, LIFT, "'lift_off' does not apply with tire_lift_off = 1"),
    ({"airborne_time": 0.01}, {}, "'airborne_time' needs tire_lift_off = 1"),
])
def test_lift_off_limit_rules(limits, params, needle):
    import qcar

    with pytest.raises(qcar.UsageError, match=needle):
        problem_of(scenario=BUMP, limits=limits, parameters=params)


def test_airborne_time_limit_holds_on_exact_resimulation_by_shooting():
    from qcar.optimizer.optimization.driver import optimize

    prob = problem_of(scenario=BUMP, design=DUAL, parameters=LIFT, limits={"airborne_time": 0.035})
    assert prob.nominal["airborne_time"] > 0.035  # the limit binds
    run = optimize(prob, method="shooting", global_phase=False)
    assert run.status == "optimal"
    exact = prob.evaluate(run.solution.values)
    assert exact["airborne_time"] <= 0.035 * (1 + 1e-3)
    assert run.active["airborne_time"]


@pytest.mark.slow
def test_airborne_time_limit_collocation_agrees_with_shooting():
    from qcar.optimizer.optimization.driver import optimize

    prob = problem_of(scenario=BUMP, design=DUAL, parameters=LIFT, limits={"airborne_time": 0.035})
    coll = optimize(prob, method="collocation")
    shoot = optimize(prob, method="shooting", global_phase=False)
    assert coll.status == shoot.status == "optimal"
    assert coll.objective_resim <= shoot.objective_resim * (1 + 1e-3)
    assert prob.evaluate(coll.solution.values)["airborne_time"] <= 0.035 * (1 + 1e-3)


# ------------------------------------------------------------------ damper tables and bump stops
CURVE = [(-1.0, -600.0), (-0.1, -150.0), (0.0, 0.0), (0.1, 450.0), (1.0, 1800.0)]  # synthetic
STOP_BUMP = {"road": "bump:h=0.02,l=0.5", "duration_s": 2.0, "lead_in_s": 0.5}
STOP = {"stop_gap_compression": 0.01, "stop_k": 1e5}  # a 10 mm gap: the 2 cm bump engages it


def test_collocation_of_a_table_a_stop_and_lift_off_against_the_exact_simulator():
    from qcar.optimizer.solvers.collocation import Grid, Transcription

    cases = [
        (dict(scenario=SHORT, design=("k2", "curve_rebound_scale"), parameters={"damper_curve": CURVE}),
         {"k2": 24000.0, "curve_rebound_scale": 1.5}, 150, 5e-3),
        (dict(scenario=BUMP, design=("b2", "k2"), parameters=LIFT), {"b2": 1550.0, "k2": 24000.0}, 150, 1e-2),
        # a stop is stiff: on a bump the grid's error at the contact dominates (2.3 % at 150/s)
        (dict(scenario=STOP_BUMP, design=("b2", "stop_gap_compression"), parameters=STOP),
         {"b2": 1550.0, "stop_gap_compression": 0.01}, 600, 2e-3),
    ]
    for keys, design, rate, peak_tol in cases:
        prob = problem_of(**keys)
        tr = Transcription(prob, Grid(intervals_per_s=rate))
        colloc, exact = tr.measure(tr.guess(design)), prob.evaluate(design)
        assert colloc["wrms"] == pytest.approx(exact["wrms"], rel=1e-3), keys
        for c in ("susp_defl", "seat_defl", "tire_load"):
            assert colloc[c] == pytest.approx(exact[c], rel=peak_tol), (keys, c)


@pytest.mark.parametrize("keys", [
    dict(scenario=SHORT, design=("k2", "curve_rebound_scale", "curve_compression_scale"),
         parameters={"damper_curve": CURVE}),
    dict(scenario=STOP_BUMP, design=("b2", "stop_gap_compression", "stop_k"), parameters=STOP),
])
def test_table_scales_and_stops_are_tuned_and_verified(keys):
    from qcar.optimizer.optimization.driver import optimize

    prob = problem_of(**keys)
    run = optimize(prob, method="shooting", global_phase=False)
    assert run.status == "optimal"
    exact = prob.evaluate(run.solution.values)
    for c, lim in prob.limits.items():
        assert exact[c] <= lim * (1 + 1e-3), c
    assert run.objective_resim < prob.objective_value(prob.nominal)
    for n, (lo, hi) in prob.bounds.items():
        assert lo <= run.solution.values[n] <= hi
