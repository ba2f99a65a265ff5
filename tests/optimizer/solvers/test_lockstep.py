"""optimizer.lockstep: solves side by side give the same numbers as one after another."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import problem_of
from qcar.models.linear import simulate
from qcar.models.scenario import Scenario
from qcar.models.vehicle import SEAT3
from qcar.optimizer import lockstep
from qcar.optimizer.globalsearch import local_solve
from qcar.optimizer.shooting import Shooting

SHORT_SCENARIO = Scenario(duration_s=1.0, lead_in_s=1.0)


@pytest.fixture(scope="module")
def problem():
    return problem_of(scenario=SHORT_SCENARIO)


def test_a_design_simulates_to_the_same_bits_alone_and_in_a_batch():
    """The premise of lockstep: the simulator treats the designs of a batch independently."""
    rng = np.random.default_rng(3)
    b1 = 600 + 800 * rng.random(7)
    k2 = 15000 + 20000 * rng.random(7)
    batch = simulate(SEAT3, {"b1": b1, "k2": k2}, SHORT_SCENARIO, ("seat_acc", "susp_defl", "tire_force"))
    for i in (0, 3, 6):
        one = simulate(SEAT3, {"b1": b1[i:i + 1], "k2": k2[i:i + 1]}, SHORT_SCENARIO,
                       ("seat_acc", "susp_defl", "tire_force"))
        for name, sig in one.signals.items():
            assert np.array_equal(sig[0], batch.signals[name][i]), name


def _solves(problem):
    others = {c: v for c, v in problem.limits.items() if c != "susp_defl"}
    starts = [{"b1": 0.9 * problem.base["b1"], "b2": problem.base["b2"], "k1": problem.base["k1"],
               "k2": 1.2 * problem.base["k2"]}, dict(problem.base)]
    tasks = []
    for f in (0.97, 0.99, 1.0):
        own = dataclasses.replace(problem, limits={**others, "susp_defl": f * problem.nominal["susp_defl"]})
        for s in starts:
            tasks.append((own, s))
    return tasks


def test_solves_in_lockstep_equal_the_same_solves_one_by_one(problem):
    tasks = _solves(problem)
    alone = [local_solve(p, Shooting(p), s, "x") for p, s in tasks]
    stats = lockstep.Stats()
    together = lockstep.run([lambda p=p, s=s: local_solve(p, Shooting(p), s, "x") for p, s in tasks], stats)
    for a, b in zip(alone, together):
        assert a.solution.values == b.solution.values
        assert a.solution.measures == b.solution.measures
        assert a.solution.iterations == b.solution.iterations
    # the rounds were shared: far fewer batches than simulations of single solves
    assert stats.largest > 9 * 2
    assert stats.rounds < sum(a.solution.evaluations for a in alone) / 9


def test_rounds_do_not_depend_on_which_solves_share_them(problem):
    tasks = _solves(problem)
    run = [lambda p=p, s=s: local_solve(p, Shooting(p), s, "x") for p, s in tasks]
    whole = lockstep.run(run)
    halves = lockstep.run(run[::2]) + lockstep.run(run[1::2])
    reordered = [halves[i // 2] if i % 2 == 0 else halves[len(run[::2]) + i // 2] for i in range(len(run))]
    assert [c.solution.values for c in whole] == [c.solution.values for c in reordered]


def test_a_failing_solve_stops_the_round_and_its_error_is_raised(problem):
    p, s = _solves(problem)[0]

    def bad():
        Shooting(p)._simulate(np.ones((1, len(p.design))))
        raise ValueError("boom")

    with pytest.raises(ValueError, match="boom"):
        lockstep.run([lambda: local_solve(p, Shooting(p), s, "x"), bad,
                      lambda: local_solve(p, Shooting(p), s, "y")])


def test_outside_a_round_simulation_is_direct(problem):
    sh = Shooting(problem)
    f, c = sh._f_and_c(np.ones((2, len(problem.design))))
    assert f.shape == (2,) and np.allclose(f, f[0])
