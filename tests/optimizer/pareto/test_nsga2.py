"""The NSGA-II front's own wording (:mod:`optimizer.pareto.nsga2`)."""
from __future__ import annotations

import pytest
from conftest import problem_of
from qcar.models.scenario import Scenario

pytest.importorskip("pymoo")


def test_a_point_over_a_limit_names_nsga2_not_collocation():
    """A point NSGA-II found within its limits that the status rule then finds over one (here a
    status tolerance of -50%: every limit must hold with half of it to spare) says what found it:
    NSGA-II, never "the collocation optimum"."""
    from qcar.optimizer.pareto.nsga2 import compute

    problem = problem_of(scenario=Scenario(duration_s=1.0, lead_in_s=1.0))
    front = compute(problem, "susp_defl", points=2, evaluations=200, tolerance=-0.5)
    over = [p for p in front.points if "optimum violates" in p.message]
    assert over, [(p.status, p.message) for p in front.points]
    assert all(p.status == "failed" and "the NSGA-II optimum violates" in p.message for p in over)
    assert not any("collocation" in p.message for p in front.points)
