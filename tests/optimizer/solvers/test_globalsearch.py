"""Strict feasibility, back-off and the global phase (issue 13).

References are independent of the code under test: a dense brute-force scan
with the exact simulator for the global optimum of a two-basin problem, a
closed-form biased "solver" for the back-off loop, and the written time
series for the re-simulated limits.
"""
import json
import math

import numpy as np
import pytest
from qcar.optimizer.backoff import margins, solve_with_backoff

# ---------------------------------------------------------------- back-off (closed form)


class _Sol:
    def __init__(self, x, success=True):
        self.values = {"x": x}
        self.success = success
        self.iterations = 5
        self.wall_s = 0.0


def test_backoff_turns_a_one_percent_violation_into_a_feasible_design():
    """A 'solver' that puts the design on its limit, x = limit, whose measure the exact
    evaluator finds 1 % higher and growing with x (1.01 x + 0.2 (x - 1)^2): the
    loop tightens until the exact value holds, in a few rounds."""
    calls = []

    def solve(nlp, prev):
        calls.append(dict(nlp))
        return _Sol(nlp["c"])

    def exact(v):
        x = v["x"]
        return {"c": 1.01 * x + 0.2 * (x - 1) ** 2}

    bo = solve_with_backoff(solve, exact, {"c": 1.0}, tolerance=1e-3)
    assert exact(bo.solution.values)["c"] <= 1.0 * (1 + 1e-3)
    assert bo.history[0]["excess"]["c"] == pytest.approx(0.01, rel=1e-12)
    assert 1 <= bo.rounds <= 3 and len(calls) == bo.rounds + 1
    # each round tightened the NLP limit, never loosened it
    lims = [c["c"] for c in calls]
    assert all(b < a for a, b in zip(lims, lims[1:]))
    assert margins(bo.resim, {"c": 1.0})["c"] >= -1e-3


def test_backoff_stops_when_a_tightened_solve_fails_and_at_its_round_limit():
    def failing(nlp, prev):
        return _Sol(nlp["c"], success=prev is None)

    bo = solve_with_backoff(failing, lambda v: {"c": 1.05 * v["x"]}, {"c": 1.0}, tolerance=1e-3)
    assert bo.rounds == 1 and not bo.solution.success

    # an evaluator the solver can never satisfy (a constant 2 % over): bounded rounds
    bo = solve_with_backoff(lambda nlp, prev: _Sol(nlp["c"]), lambda v: {"c": 1.02}, {"c": 1.0},
                            tolerance=1e-3, max_rounds=3)
    assert bo.rounds == 3 and bo.resim["c"] > 1.001


# ---------------------------------------------------------------- two basins

# Peak suspension deflection is not monotone in k2 on the default record: with
# susp_defl <= 0.016 m the feasible k2 within these bounds falls into two windows,
# about 11,900-13,300 N/m and 16,800-21,600 N/m, and a_w grows with k2. A local
# solver from the nominal design (clipped to 21,600) stops at the edge of the upper window.
TWO_BASINS = {"design": ("k2",), "bounds": {"k2": (10800.0, 21600.0)},
              "limits": {"susp_defl": 0.016, "tire_load": 0.45}}


@pytest.fixture(scope="module")
def two_basins():
    from conftest import problem_of

    prob = problem_of(**TWO_BASINS)
    # brute force in two stages of the exact simulator: 201 designs over the bounds (54 N/m
    # apart: every feasible window is about 1,400 N/m wide), then 201 designs between the
    # best one's neighbours (0.54 N/m apart, finer than one grid of 1,601 at a quarter of its cost)
    from qcar.models.linear import simulate
    from qcar.optimizer.objectives import measure_simulation

    names = ("wrms", *prob.limits)
    limits = np.array([prob.limits[c] for c in names[1:]])

    def best_of(k2):
        sim = simulate(prob.model, {**prob.base, "k2": k2}, prob.scenario,
                       outputs=("seat_acc", "seat_defl", "susp_defl", "tire_force"))
        m = np.array([[measure_simulation(sim, names, i)[n] for n in names] for i in range(k2.size)])
        f = np.where(np.all(m[:, 1:] <= limits, axis=1), m[:, 0], np.inf)
        i = int(np.argmin(f))
        assert np.isfinite(f[i])
        return i, float(k2[i]), float(f[i])

    coarse = np.linspace(10800.0, 21600.0, 201)
    i, k2_best, f_best = best_of(coarse)
    _, k2_fine, f_fine = best_of(np.linspace(coarse[max(i - 1, 0)], coarse[min(i + 1, 200)], 201))
    if f_fine < f_best:
        k2_best, f_best = k2_fine, f_fine
    return prob, k2_best, f_best


def test_global_phase_finds_the_better_basin(two_basins):
    from qcar.optimizer.globalsearch import search

    prob, k2_best, f_best = two_basins
    local = search(prob, starts=1).best      # SLSQP from nominal only
    glob = search(prob, starts=2).best       # plus the best of a Sobol screen
    # the problem really has two basins: the local solve lands > 5 % worse
    assert local.objective > f_best * 1.05, (local.objective, f_best)
    # the global phase reaches the brute-force optimum (found to 0.54 N/m)
    assert glob.excess <= 1e-6
    assert abs(glob.solution.values["k2"] - k2_best) < 20.0
    assert glob.objective <= f_best * (1 + 1e-6)
    assert glob.objective >= f_best * (1 - 1e-3)


def _cli_args(tmp_path, name, *extra):
    args = ["optimize", "--design", "k2", "--bounds", "k2=10800:21600", "--limit", "susp_defl=0.016",
            "--limit", "tire_load=0.45", "--method", "shooting", *extra, "--out", str(tmp_path / name)]
    return args


def test_cli_global_on_and_off(tmp_path, capsys, two_basins):
    from qcar.optimizer.cli import main

    _, _, f_best = two_basins
    docs = {}
    for name, extra in (("on", ()), ("off", ("--global", "off"))):
        assert main(_cli_args(tmp_path, name, *extra)) == 0
        docs[name] = json.loads((tmp_path / name / "optimum.json").read_text())
    capsys.readouterr()
    on, off = docs["on"], docs["off"]
    assert on["status"] == off["status"] == "optimal"
    assert on["objective"]["optimal"] == pytest.approx(f_best, rel=1e-3)
    assert off["objective"]["optimal"] > f_best * 1.05
    g = on["solver"]["global"]
    assert g["starts"] == 2 and g["screened"] >= 32 and len(g["candidates"]) == 2
    assert "global" not in off["solver"]
    for c in on["constraints"]:
        assert c["margin"] >= -1e-3 and math.isclose(c["margin"], 1 - c["optimal"] / c["limit"])


@pytest.mark.parametrize("extra, words", [(("--starts", "0"), ["--starts", ">= 1"]),
                                          (("--starts", "3", "--global", "off"), ["--starts", "global"])])
def test_bad_global_options(tmp_path, capsys, extra, words):
    from qcar.optimizer.cli import main

    try:
        code = main(_cli_args(tmp_path, "bad", *extra))
    except SystemExit as exc:
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert all(w in err for w in words), err
    assert not (tmp_path / "bad").exists()


@pytest.mark.slow
def test_backoff_makes_a_coarse_grid_optimum_strictly_feasible(tmp_path, capsys):
    """At 50 intervals/s collocation under-resolves the tyre-force peak by 1-3 %: the first
    solve violates a limit by more than the tolerance on re-simulation, and back-off
    turns it into an optimum that holds every limit within 0.1 % (checked on the
    written time series)."""
    from qcar.models.parameters import G0
    from qcar.optimizer.cli import main

    out = tmp_path / "o"
    assert main(["optimize", "--grid-rate", "50", "--global", "off", "--out", str(out)]) == 0
    capsys.readouterr()
    doc = json.loads((out / "optimum.json").read_text())
    assert doc["status"] == "optimal"
    s = doc["solver"]
    assert s["backoff_rounds"] >= 1 and len(s["backoff"]) == s["backoff_rounds"] + 1
    assert max(s["backoff"][0]["excess"].values()) > 5e-3   # the first solve violated
    assert s["backoff_rounds"] <= 4
    rows = np.genfromtxt(out / "optimal.csv", delimiter=",", names=True)
    v = doc["vehicle"]
    load = (v["mp"] + v["ms"] + v["mu"]) * G0
    peaks = {"susp_defl": np.abs(rows["susp_defl"]).max(), "seat_defl": np.abs(rows["seat_defl"]).max(),
             "tire_load": np.abs(rows["tire_force"]).max() / load,
             "lift_off": rows["tire_force"].max() / load}   # one-sided: the unloading side
    assert {c["name"] for c in doc["constraints"]} == set(peaks)
    for c in doc["constraints"]:
        assert peaks[c["name"]] <= c["limit"] * (1 + 1e-3), c
        assert s["nlp_limits"][c["name"]] <= c["limit"]


def test_best_verified_takes_the_best_converged_candidate_within_the_tolerance():
    """The driver's candidate choice (the status rule's last part): a candidate counts only
    when its solve is accepted and it holds every limit within the 0.1 % rule."""
    from qcar.optimizer.driver import best_verified
    from qcar.optimizer.globalsearch import Candidate
    from qcar.optimizer.solution import Solution

    def cand(obj, excess, ok=True, source="sobol"):
        sol = Solution(success=ok, status="x", values={}, measures={}, objective=obj, iterations=0,
                       wall_s=0.0)
        return Candidate(sol, {}, source, obj, excess)

    over = cand(0.300, 2e-3)                 # the best objective, but 0.2 % over a limit
    within = cand(0.305, 9e-4, source="start")  # 0.09 % over: within the rule
    lost = cand(0.301, -0.01, ok=False)      # inside the limits, but its solve was not accepted
    worse = cand(0.310, -0.02)
    assert best_verified([over, within, lost, worse], 1e-3) is within
    assert best_verified([over, lost], 1e-3) is None
    assert best_verified([worse, within], 1e-4) is worse
