"""The exact front (``qcar pareto --method shooting``, :mod:`optimizer.pareto.exact`).

The contract tests every front must pass (files, columns, monotone objective, no
random design or independent local solve beating a point, the loose end against
``qcar optimize``, same bytes for any ``--jobs``) run for both methods in
``tests/optimizer/pareto/test_front.py``; here are the exact front's own rules.
"""
from __future__ import annotations

import subprocess
import sys

import pytest
from conftest import problem_of
from qcar.models.scenario import Scenario
from qcar.optimizer.errors import UsageError
from qcar.optimizer.pareto import compute_front, front_method
from qcar.optimizer.pareto.exact import compute
from qcar.optimizer.shooting import Shooting

SHORT = Scenario(duration_s=1.0, lead_in_s=1.0)


@pytest.fixture(scope="module")
def problem():
    return problem_of(scenario=SHORT)


@pytest.fixture(scope="module")
def front_from_nominal(problem):
    """A 3-point susp_defl front without the global phase: two tests read it."""
    return compute(problem, "susp_defl", points=3, jobs=1, global_phase=False)


def test_every_point_holds_every_limit_exactly_on_resimulation(problem):
    """Strict feasibility without the status rule's 0.1 %: SLSQP constrains every sample."""
    fr = compute(problem, "tire_load", points=4, jobs=1)
    assert [p.status for p in fr.points] == ["optimal"] * 4
    for p in fr.points:
        assert min(p.margins.values()) >= -1e-6, (p.index, p.margins)
        assert p.backoff_rounds == 0
    # the loose end is where the limit stops being active: the relaxed optimum itself
    assert fr.points[-1].start.startswith("relaxed")
    assert fr.points[-1].resim["tire_load"] == pytest.approx(fr.range[1], rel=1e-9)


def test_a_user_range_below_the_tight_end_gives_infeasible_rows_and_goes_on(problem):
    lo = 0.5 * problem.nominal["susp_defl"]
    fr = compute(problem, "susp_defl", points=3, range_=(lo, problem.nominal["susp_defl"]), jobs=1)
    assert fr.range_source == "user"
    assert fr.points[0].status == "infeasible", fr.points[0].message
    assert fr.points[-1].status == "optimal"
    # the nominal design meets the loosest limit, so that point is at least as good as nominal
    assert fr.points[-1].objective <= fr.nominal_objective * (1 + 1e-9)


def test_without_the_global_phase_the_points_start_from_the_nominal_design(problem, front_from_nominal):
    fr = front_from_nominal
    assert fr.global_search is None and fr.sweep["screened"] == 0
    assert all(p.ok for p in fr.points)
    assert fr.points[0].start.startswith("SLSQP from the nominal design")
    # an independent check of one point: SLSQP from another start under its limits
    p = fr.points[1]
    own = problem.with_limits({"susp_defl": p.limit})
    s = Shooting(own).solve(start={"b1": 1.5 * problem.base["b1"], "b2": problem.base["b2"],
                                   "k1": problem.base["k1"], "k2": 0.8 * problem.base["k2"]})
    assert p.objective <= s.objective * (1 + 1e-3)


def test_the_front_is_the_same_split_over_processes_or_not(problem):
    a = compute(problem, "susp_defl", points=3, jobs=1)
    b = compute(problem, "susp_defl", points=3, jobs=2)
    assert [p.values for p in a.points] == [p.values for p in b.points]
    assert [p.start for p in a.points] == [p.start for p in b.points]


def test_which_method_computes_a_front(problem):
    assert front_method(None, problem) == "shooting"
    assert front_method(None, problem, grid_given=True) == "collocation"
    assert front_method("collocation", problem) == "collocation"
    stationary = problem_of(statistic="stationary")
    assert front_method(None, stationary) == "lyapunov"
    with pytest.raises(UsageError, match="record statistic"):
        front_method("shooting", stationary)
    with pytest.raises(UsageError, match="apply to --method collocation"):
        front_method("shooting", problem, grid_given=True)
    with pytest.raises(UsageError, match="unknown front method"):
        compute_front(problem, "susp_defl", method="nsga3")


@pytest.mark.parametrize("args,needle", [
    (["--method", "shooting", "--statistic", "stationary"], "computes fronts of the record statistic"),
    (["--method", "nsga2", "--statistic", "stationary"], "computes fronts of the record statistic"),
    (["--method", "shooting", "--grid-rate", "100"], "apply to --method collocation"),
    (["--method", "simplex"], "invalid choice"),
])
def test_bad_method_options_exit_2_one_line_nothing_written(tmp_path, args, needle):
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "qcar", "pareto", "--tradeoff", "susp_defl", *args,
                        "--out", str(out)], capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert needle in lines[-1], r.stderr
    if "invalid choice" not in needle:
        assert len(lines) == 1
    assert list(tmp_path.iterdir()) == []


def test_a_shooting_front_is_as_good_as_polishing_each_point_alone(problem, front_from_nominal):
    """The lockstep batching changes no number: each point equals SLSQP from the same start
    under the same limits (in the same order: the order of SLSQP's constraints)."""
    import dataclasses

    fr = front_from_nominal
    others = {c: v for c, v in problem.limits.items() if c != "susp_defl"}
    checked = 0
    for p in fr.points:
        if p.start != "SLSQP from the nominal design":
            continue
        own = dataclasses.replace(problem, limits={**others, "susp_defl": p.limit})
        alone = Shooting(own).solve(start=dict(problem.base))
        assert alone.values == p.values and alone.iterations == p.iterations
        checked += 1
    assert checked >= 2


# --------------------------------------------------------------------------- nsga2

def test_an_nsga2_front_holds_its_limits_and_dominates_no_shooting_point(problem):
    """--method nsga2: each verified point is an evaluated design within its exact limits,
    and none beats the exact (shooting) front by more than 0.1 %: the shooting front is
    the reference it is measured against (README, Pareto fronts)."""
    pytest.importorskip("pymoo")
    from qcar.optimizer.pareto import nsga2

    ga = nsga2.compute(problem, "susp_defl", points=5, evaluations=2000)
    assert ga.method == "nsga2" and ga.sweep["evaluations"] == 2000
    ok = [p for p in ga.points if p.ok]
    assert len(ok) >= 3
    for p in ok:
        assert min(p.margins.values()) >= -1e-9, p.margins
        assert {k: p.resim[k] for k in p.solver_measures} == pytest.approx(p.solver_measures, rel=1e-12)
    ex = compute(problem, "susp_defl", points=5, jobs=1)
    for q in (p for p in ex.points if p.ok):
        for p in ok:
            better_both = p.resim["susp_defl"] <= q.resim["susp_defl"] and p.objective <= q.objective
            assert not (better_both and (p.objective < q.objective * (1 - 1e-3)
                                         or p.resim["susp_defl"] < q.resim["susp_defl"] * (1 - 1e-3))), (
                p.index, q.index)


def test_nsga2_without_pymoo_is_a_one_line_usage_error(problem, monkeypatch):
    from qcar.optimizer.pareto import nsga2

    monkeypatch.setitem(sys.modules, "pymoo", None)
    monkeypatch.setitem(sys.modules, "pymoo.algorithms.moo.nsga2", None)
    with pytest.raises(UsageError, match=r"pip install 'qcar\[nsga2\]'"):
        nsga2.compute(problem, "susp_defl", points=3, evaluations=200)


def test_nsga2_from_the_command_line_writes_the_same_files(tmp_path):
    pytest.importorskip("pymoo")
    out = tmp_path / "ga"
    r = subprocess.run([sys.executable, "-m", "qcar", "pareto", "--tradeoff", "tire_load", "--points", "3",
                        "--duration", "1", "--lead-in", "1", "--method", "nsga2", "--quiet", "--out",
                        str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in out.iterdir()) == ["pareto.csv", "pareto.json", "pareto.png",
                                                     "report.html", "report.md"]
    import json

    doc = json.loads((out / "pareto.json").read_text())
    assert doc["solver"]["method"] == "nsga2" and doc["solver"]["evaluations"] == 10000
    r = subprocess.run([sys.executable, "-m", "qcar", "pareto", "--tradeoff", "tire_load", "--method",
                        "nsga2", "--starts", "3", "--out", str(tmp_path / "x")], capture_output=True,
                       text=True)
    assert r.returncode == 2 and "has none" in r.stderr and not (tmp_path / "x").exists()


def test_with_one_start_the_points_still_start_from_a_screen(problem):
    """--starts 1: the global phase screens nothing itself, so the front screens the
    bounds on its own (the points start from the cloud, as with more starts)."""
    fr = compute(problem, "susp_defl", points=3, jobs=1, starts=1)
    assert fr.sweep["screened"] == 256
    assert all(p.start.startswith("SLSQP from a cloud design") or "point" in p.start
               for p in fr.points[:-1]), [p.start for p in fr.points]


def test_a_point_takes_the_best_converged_candidate():
    """A better candidate that did not converge never hides a converged one that holds."""
    from qcar.optimizer.globalsearch import Candidate
    from qcar.optimizer.pareto.exact import _take
    from qcar.optimizer.solution import Solution

    def cand(obj, ok):
        sol = Solution(success=ok, status="x", values={"b1": obj}, measures={}, objective=obj,
                       iterations=1, wall_s=0.0)
        return Candidate(sol, {}, f"c{obj}", obj, -0.01)

    best, how = [cand(1.0, True)], [""]
    changed = _take(best, how, [0, 0], [cand(0.5, False), cand(0.8, True)])
    assert changed == {0} and best[0].objective == 0.8 and how[0] == "SLSQP from c0.8"
