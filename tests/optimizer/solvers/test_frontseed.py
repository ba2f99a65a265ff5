"""Seeding a front's points from the global phase's cloud (issue 13, part 3).

References independent of the code under test: hand-made clouds whose ranking is
known, and dense brute-force scans of one design variable with the exact
simulator (``models.metrics.evaluate``) on a short record.
"""
import dataclasses

import numpy as np
import pytest
from qcar.optimizer.globalsearch import MIN_DISTANCE, Cloud

SHORT = {"duration_s": 1.0, "lead_in_s": 1.0}
#: One design variable, two other limits: within them k2 is feasible on about
#: 22,500-36,070 N/m, and the peak suspension deflection has a local minimum near
#: 25,500 N/m (0.01320 m) besides the feasible set's edge at 36,070 N/m (0.01217 m).
K2 = {"design": ("k2",), "bounds": {"k2": (10800.0, 48000.0)},
      "limits": {"seat_defl": 0.008, "tire_load": 0.235}}


class _Problem:
    objective = (("wrms", 1.0),)
    design = ("a", "b")
    bounds = {"a": (0.0, 1.0), "b": (0.0, 1.0)}


def _cloud():
    # five designs: objective f, constraint c (limit 1)
    x = np.array([[0.1, 0.1], [0.9, 0.9], [0.12, 0.1], [0.5, 0.5], [0.3, 0.7]])
    return Cloud(("a", "b"), x, {"wrms": np.array([3.0, 1.0, 2.0, 4.0, 0.5]),
                                 "c": np.array([0.5, 0.9, 0.99, 1.2, 1.05])})


def test_cloud_ranks_feasible_by_objective_then_by_excess_and_skips_near_designs():
    cl = _cloud()
    lim = {"c": 1.0}
    # feasible: 1 (f 1), 2 (f 2), 0 (f 3); then infeasible by excess: 4 (5 %), 3 (20 %)
    assert cl.ranked(_Problem.objective, lim, 5, _Problem.bounds) == [1, 2, 4, 3]  # 0 is within 2 % of 2
    assert MIN_DISTANCE > 0.02
    assert cl.ranked(_Problem.objective, lim, 2, _Problem.bounds) == [1, 2]
    # a design already taken excludes its neighbours
    assert cl.ranked(_Problem.objective, lim, 2, _Problem.bounds, [np.array([0.9, 0.88])]) == [2, 4]
    # a looser limit makes 4 feasible and the best
    assert cl.ranked(_Problem.objective, {"c": 1.1}, 1, _Problem.bounds) == [4]
    np.testing.assert_allclose(cl.excess(lim), [-0.5, -0.1, -0.01, 0.2, 0.05])


def test_starts_for_puts_the_given_design_first_and_drops_cloud_designs_near_it():
    from qcar.optimizer.frontseed import starts_for

    cl = _cloud()
    extra = [{"a": 0.9, "b": 0.91}, {"a": float("nan"), "b": 0}]   # the second is not a design
    starts = starts_for(cl, _Problem, {"c": 1.0}, 2, extra=extra)
    assert starts == [({"a": 0.9, "b": 0.91}, "given"), ({"a": 0.12, "b": 0.1}, "cloud"),
                      ({"a": 0.3, "b": 0.7}, "cloud")]


@pytest.fixture(scope="module")
def k2_scan():
    """The exact simulator over 3,721 values of k2 (10 N/m apart), in one batch."""
    from conftest import problem_of
    from qcar.models.metrics import evaluate
    from qcar.models.scenario import Scenario

    prob = problem_of(scenario=Scenario(**SHORT), **K2)
    k2 = np.linspace(10800.0, 48000.0, 3721)
    m = evaluate(prob.model, {**prob.base, "k2": k2}, prob.scenario, stationary=False)
    ok = (m["seat_suspension_defl_max"] <= K2["limits"]["seat_defl"]) & \
         (m["tire_load_ratio_max"] <= K2["limits"]["tire_load"])
    return prob, k2, m, ok


def test_tightest_exact_reaches_the_brute_force_minimum_and_tightest_escapes_the_local_one(k2_scan):
    from qcar.optimizer import frontseed
    from qcar.optimizer.globalsearch import screen_cloud

    prob, k2, m, ok = k2_scan
    i = int(np.argmin(np.where(ok, m["suspension_defl_max"], np.inf)))
    best_k2, best = k2[i], m["suspension_defl_max"][i]
    assert 35000 < best_k2 < 37000   # the scan's edge of the feasible set
    value, design, held = frontseed.tightest_exact(prob, prob.limits, "susp_defl", {"k2": 30000.0})
    assert held and abs(design["k2"] - best_k2) < 20.0
    assert best * (1 - 1e-3) <= value <= best * (1 + 1e-6)
    # from 24,000 N/m SLSQP stops in the local minimum near 25,500 N/m, > 5 % worse ...
    local = frontseed.tightest_exact(prob, prob.limits, "susp_defl", {"k2": 24000.0})
    assert local[2] and local[0] > best * 1.05
    # ... and the cloud's starts (smallest measure within the other limits) reach the edge
    relaxed = dataclasses.replace(prob, limits={**prob.limits, "susp_defl": 1.0})
    got = frontseed.tightest(prob, screen_cloud(relaxed, 32), prob.limits, "susp_defl", [{"k2": 24000.0}])
    assert got is not None and got[0] <= best * (1 + 1e-6) and abs(got[1]["k2"] - best_k2) < 20.0


def test_seed_point_polishes_to_the_brute_force_optimum_within_every_limit(k2_scan):
    """Under a susp_defl limit of 0.0130 m the feasible k2 is only the upper window
    (about 30,900-36,070 N/m); a_w grows with k2, so the optimum is its lower edge.
    A start in the infeasible lower window (25,000 N/m) alone does not get there; the
    cloud's best design does, and the result holds every limit on re-simulation."""
    from qcar.optimizer import frontseed
    from qcar.optimizer.globalsearch import screen_cloud

    prob, k2, m, ok = k2_scan
    lim = {**K2["limits"], "susp_defl": 0.0130}
    sel = ok & (m["suspension_defl_max"] <= lim["susp_defl"])
    i = int(np.argmin(np.where(sel, m["seat_wrms"], np.inf)))
    assert sel.any() and 30000 < k2[i] < 32000
    relaxed = dataclasses.replace(prob, limits={**prob.limits, "susp_defl": 1.0})
    cands = frontseed.seed_point(prob, screen_cloud(relaxed, 32), lim, extra=[{"k2": 25000.0}])
    assert {c.source for c in cands} == {"given", "cloud"}
    given = next(c for c in cands if c.source == "given")
    assert given.excess > 1e-3            # alone it stays in the infeasible window
    best = cands[0]
    assert best.source == "cloud"
    assert best.excess <= 1e-6 and best.solution.success
    assert best.objective <= m["seat_wrms"][i] * (1 + 1e-6)
    assert best.objective >= m["seat_wrms"][i] * (1 - 1e-3)
    again = prob.evaluate(best.solution.values)
    for c, v in lim.items():
        assert again[c] <= v * (1 + 1e-6), (c, again[c], v)


def test_carry_tighter_takes_the_best_tighter_verified_design():
    from qcar.optimizer.frontseed import carry_tighter

    #        tight ............................................ loose
    got = carry_tighter([None, 0.50, 0.40, 0.45, None, 0.30, 0.40 * (1 + 1e-12)])
    assert got == [None, None, None, 2, 2, None, 5]
    assert carry_tighter([]) == [] and carry_tighter([None, None]) == [None, None]


def test_improve_rescues_a_failed_point_and_replaces_a_local_optimum_only(k2_scan):
    """Three points of the k2 problem under susp_defl <= 0.0130 m: one that did not verify
    (its design in the infeasible lower window), one verified in a worse place (a_w of the
    feasible window's upper edge, 36,000 N/m), one verified 0.1 % better than the
    brute-force optimum (as a point that uses some of the 0.1 % tolerance can be).
    ``improve`` returns the optimum for the first two and nothing for the third."""
    from qcar.optimizer import frontseed
    from qcar.optimizer.globalsearch import screen_cloud

    prob, k2, m, ok = k2_scan
    lim = {**K2["limits"], "susp_defl": 0.0130}
    sel = ok & (m["suspension_defl_max"] <= lim["susp_defl"])
    f_best = float(np.min(np.where(sel, m["seat_wrms"], np.inf)))
    upper = prob.evaluate({"k2": 36000.0})["wrms"]
    assert upper > f_best * 1.1
    relaxed = dataclasses.replace(prob, limits={**prob.limits, "susp_defl": 1.0})
    cloud = screen_cloud(relaxed, 32)
    tasks = []

    def mapper(fn, ts):
        tasks.extend(ts)
        return [fn(t) for t in ts]

    got = frontseed.improve(prob, cloud, [lim] * 3, [{"k2": 25000.0}, {"k2": 36000.0}, {"k2": 31000.0}],
                            [None, upper, f_best * (1 - 1e-3)], 1e-3, mapper=mapper)
    assert len(tasks) == 3
    assert [src for _, src in tasks[0][2]] == ["given", "cloud"]   # a failed point: its own design too
    assert [src for _, src in tasks[1][2]] == ["cloud"]
    for c in got[:2]:
        assert c is not None and c.excess <= 1e-6
        assert f_best * (1 - 1e-3) <= c.objective <= f_best * (1 + 1e-6)
    assert got[2] is None


@pytest.mark.slow
@pytest.mark.parametrize("method", ["shooting", "collocation"])
def test_default_front_verifies_strictly_and_nsga2_dominates_no_point(tmp_path, method):
    """The default 15-point ``susp_defl`` front, by each method: every point verifies (the
    tight end included; the shooting front's points hold every limit exactly), and pymoo's
    NSGA-II (population 100, 10,000 evaluations, seed 1), held to the same exact limits on
    the exact batched simulator (``models.metrics.evaluate``), dominates no point by more
    than 0.1 %."""
    import csv
    import json
    import subprocess
    import sys

    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.core.problem import Problem
    from pymoo.optimize import minimize
    from qcar.models.metrics import evaluate
    from qcar.models.scenario import Scenario
    from qcar.models.vehicle import get_model

    out = tmp_path / "front"
    r = subprocess.run([sys.executable, "-m", "qcar", "pareto", "--tradeoff", "susp_defl", "--quiet",
                        "--method", method, "--out", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    doc = json.loads((out / "pareto.json").read_text())
    rows = list(csv.DictReader((out / "pareto.csv").open()))
    assert doc["status"] == "complete" and len(rows) == 15
    strict = 1e-6 if method == "shooting" else 1e-3
    for row in rows:
        assert row["status"] == "optimal" and all(float(v) >= -strict for k, v in row.items()
                                                  if k.endswith("_margin")), row
    lim = {c["name"]: c["limit"] for c in doc["limits"]}
    names = list(doc["design"])
    model, scenario = get_model(doc["model"]), Scenario(**doc["scenario"])
    seen = []

    class Car(Problem):
        def __init__(self):
            super().__init__(n_var=len(names), n_obj=2, n_ieq_constr=2,
                             xl=np.array([doc["bounds"][n][0] for n in names]),
                             xu=np.array([doc["bounds"][n][1] for n in names]))

        def _evaluate(self, x, out, *args, **kwargs):
            m = evaluate(model, {**doc["vehicle"], **{n: x[:, j] for j, n in enumerate(names)}},
                         scenario, stationary=False)
            f = np.column_stack([m["suspension_defl_max"], m["seat_wrms"]])
            g = np.column_stack([m["seat_suspension_defl_max"] / lim["seat_defl"] - 1,
                                 m["tire_load_ratio_max"] / lim["tire_load"] - 1])
            seen.append(f[np.all(g <= 0, axis=1)])
            out["F"], out["G"] = f, g

    minimize(Car(), NSGA2(pop_size=100), ("n_eval", 10000), seed=1, verbose=False)
    b = np.vstack(seen)
    assert len(b) > 1000
    for row in rows:
        p = np.array([float(row["suspension_defl_max"]), float(row["objective"])])
        le = np.all(b <= p, axis=1)
        worst = float(np.max(1 - b[le] / p)) if le.any() else 0.0
        assert worst <= 1e-3, (row["point"], worst)


# ---------------------------------------------------------------- the status rule (SLSQP exit mode 8)
def _stop_with_mode_8(monkeypatch, calls: int = 1, maxiter: int | None = None):
    """scipy's SLSQP, its first ``calls`` results relabelled exit mode 8 ("Positive directional
    derivative for linesearch"), as it ends on some machines at the right point; with
    ``maxiter`` those solves are also cut short, so they stop short of the optimum."""
    import scipy.optimize

    real = scipy.optimize.minimize
    seen = []

    def minimize(*args, **kwargs):
        seen.append(1)
        if len(seen) <= calls and maxiter is not None:
            kwargs = {**kwargs, "options": {**kwargs.get("options", {}), "maxiter": maxiter}}
        res = real(*args, **kwargs)
        if len(seen) <= calls:
            res.status, res.success = 8, False
            res.message = "Positive directional derivative for linesearch"
        return res

    monkeypatch.setattr(scipy.optimize, "minimize", minimize)
    return seen


def test_converged_accepts_the_named_statuses_only():
    from qcar.optimizer.solution import converged, descended, no_descent

    assert converged("slsqp", 0) and not converged("slsqp", 9) and not converged("slsqp", 4)
    assert not converged("slsqp", 8)                          # mode 8 needs its re-check
    assert converged("slsqp", 8, lambda: True) and not converged("slsqp", 8, lambda: False)
    assert not converged("slsqp", 9, lambda: True)            # only mode 8 is re-checked
    assert converged("ipopt", "Solve_Succeeded") and converged("ipopt", "Solved_To_Acceptable_Level")
    assert not converged("ipopt", "Maximum_Iterations_Exceeded")
    assert not converged("ipopt", "Infeasible_Problem_Detected")
    # a restart that ends as feasible and 1e-4 better is a descent; 1e-8 better is not
    assert not no_descent(1.0, 0.0, 1.0 - 1e-4, 0.0) and no_descent(1.0, 0.0, 1.0 - 1e-8, 0.0)
    # better but further from feasibility: no descent; closer to feasibility: a descent
    assert no_descent(1.0, 0.0, 0.9, 0.01) and not no_descent(1.0, 0.02, 1.5, 0.0)
    assert descended(1.0, 0.02, 1.5, 0.0) and not descended(1.0, 0.0, 0.9, 0.01)
    # a stop with a limit violated is never accepted, even where the restart stays put
    assert not no_descent(1.0, 0.02, 1.0, 0.02) and not descended(1.0, 0.02, 1.0, 0.02)


def test_slsqp_accepts_mode_8_where_a_restart_finds_no_descent_and_follows_one_that_does():
    """``shooting.slsqp`` on min (x - 1)^2 with a scripted solver: mode 8 at the minimum is
    accepted (the restart stays); mode 8 short of it is not (the restart goes on down, and
    its result is judged instead); a restart that always descends is never accepted."""
    from types import SimpleNamespace

    from qcar.optimizer.shooting import slsqp

    def merit(x):
        return float((x[0] - 1.0) ** 2), 0.0

    def run_from(script):
        it = iter(script)
        return lambda x: (lambda p: SimpleNamespace(x=np.array([p[0]]), status=p[1], nit=3))(next(it))

    res, ok, nit = slsqp(run_from([(1.0, 8), (1.0, 0)]), np.array([3.0]), merit)
    assert ok and res.x[0] == 1.0 and nit == 6
    res, ok, _ = slsqp(run_from([(1.5, 8), (1.0, 8), (1.0, 8)]), np.array([3.0]), merit)
    assert ok and res.x[0] == 1.0                 # the first point was not the answer
    res, ok, _ = slsqp(run_from([(2.0, 8), (1.5, 8), (1.2, 8), (1.1, 8)]), np.array([3.0]), merit)
    assert not ok                                 # still descending after every restart
    res, ok, _ = slsqp(run_from([(1.5, 9)]), np.array([3.0]), merit)
    assert not ok and res.x[0] == 1.5             # the iteration limit is never accepted
    # a stop at 0.2 with the constraint x >= 0.5 violated by 0.3: the restart stays there,
    # so the point is not accepted, and no second restart is spent on it
    res, ok, nit = slsqp(run_from([(0.2, 8), (0.2, 8)]), np.array([3.0]),
                         lambda x: (float((x[0] - 1.0) ** 2), max(0.0, 0.5 - float(x[0]))))
    assert not ok and res.x[0] == 0.2 and nit == 6


def test_tightest_exact_holds_when_slsqp_stops_with_mode_8_at_the_brute_force_minimum(k2_scan, monkeypatch):
    """The failure seen on other machines, made deterministic: SLSQP's epigraph solve ends
    at the right k2 with exit mode 8. The re-check finds no descent, so the tight end holds
    (the brute-force scan is the reference); a mode 8 short of the minimum (a 2-iteration
    solve) is not trusted: the restart carries on to the same minimum."""
    from qcar.optimizer import frontseed

    prob, k2, m, ok = k2_scan
    i = int(np.argmin(np.where(ok, m["suspension_defl_max"], np.inf)))
    best_k2, best = k2[i], m["suspension_defl_max"][i]
    for maxiter in (None, 2):
        seen = _stop_with_mode_8(monkeypatch, maxiter=maxiter)
        value, design, held = frontseed.tightest_exact(prob, prob.limits, "susp_defl", {"k2": 30000.0})
        assert len(seen) >= 2                     # the re-check ran
        assert held and abs(design["k2"] - best_k2) < 20.0, (maxiter, design)
        assert best * (1 - 1e-3) <= value <= best * (1 + 1e-6)
        again = prob.evaluate(design)
        for c, v in K2["limits"].items():
            assert again[c] <= v * (1 + 1e-6), (c, again[c], v)


def test_a_polish_that_stops_with_mode_8_at_the_optimum_is_a_held_candidate(k2_scan, monkeypatch):
    """The global phase's and the fronts' polishes (``local_solve``) judge SLSQP by the
    same rule: mode 8 at the brute-force optimum is a converged candidate."""
    from qcar.optimizer.globalsearch import local_solve
    from qcar.optimizer.shooting import Shooting

    prob, k2, m, ok = k2_scan
    lim = {**K2["limits"], "susp_defl": 0.0130}
    sel = ok & (m["suspension_defl_max"] <= lim["susp_defl"])
    f_best = float(np.min(np.where(sel, m["seat_wrms"], np.inf)))
    own = dataclasses.replace(prob, limits=lim)
    _stop_with_mode_8(monkeypatch)
    cand = local_solve(own, Shooting(own), {"k2": 32000.0}, "sobol")
    assert cand.solution.code in (0, 8) and cand.solution.success
    assert cand.excess <= 1e-6 and f_best * (1 - 1e-3) <= cand.objective <= f_best * (1 + 1e-6)
