"""Every registered method implements :class:`optimizer.methods.Method`: ``guess``, ``solve``,
``measure``, ``warm`` and a typed ``record``, which is all the driver calls."""
from __future__ import annotations

import inspect

import pytest
from qcar.optimizer import methods as mm
from qcar.optimizer.collocation import Grid
from qcar.optimizer.problem import resolve
from qcar.optimizer.solution import Solution
from qcar.optimizer.spec import METHODS as SPEC_METHODS
from qcar.optimizer.spec import ProblemSpec

SHORT_SC = {"duration_s": 0.5, "lead_in_s": 0.2}
PROTOCOL = ("limits", "guess", "solve", "measure", "warm", "record")


@pytest.fixture(scope="module")
def built():
    record = resolve(ProblemSpec(scenario=dict(SHORT_SC)))
    stationary = resolve(ProblemSpec(statistic="stationary"))
    return {name: mm.make_method(name, stationary if name == "lyapunov" else record, Grid(intervals_per_s=60))
            for name in mm.METHODS}


def test_the_registry_is_the_spec_s_method_names():
    assert tuple(mm.METHODS) == SPEC_METHODS


@pytest.mark.parametrize("name", SPEC_METHODS)
def test_every_registered_method_implements_the_protocol(built, name):
    m = built[name]
    assert isinstance(m, mm.Method)
    for attr in PROTOCOL:
        fn = getattr(type(m), attr)
        assert callable(fn) and inspect.getdoc(fn), f"{name}.{attr} is undocumented"
    assert m.name == name and isinstance(m.exact, bool)
    assert isinstance(m.record(), mm.MethodRecord)
    assert m.nlp_variables >= len(m.problem.design) and m.build_s >= 0.0


@pytest.mark.parametrize("name", SPEC_METHODS)
def test_a_guess_is_the_design_and_an_exact_method_measures_it_exactly(built, name):
    m = built[name]
    p = m.problem
    design = {n: float(lo + 0.4 * (hi - lo)) for n, (lo, hi) in p.bounds.items() if n in p.design}
    g = m.guess(design)
    assert isinstance(g, mm.Guess) and g.design == design
    got, exact = m.measure(g), p.evaluate(design)
    assert p.limits
    for c in p.limits:
        if m.exact:
            assert got[c] == pytest.approx(exact[c], rel=1e-6)
        else:  # collocation reads the peaks at its points: near the exact value, not on it
            assert got[c] == pytest.approx(exact[c], rel=0.05)
            assert got[c] != exact[c]


def test_warm_gives_a_start_the_method_solves_from(built):
    m = built["shooting"]
    sol = Solution(success=True, status="x", values={n: float(m.problem.base[n]) for n in m.problem.design},
                   measures={}, objective=0.0, iterations=0, wall_s=0.0)
    assert m.warm(sol) == sol.values
    assert built["collocation"].warm(sol) is sol  # primal and dual, where it has them
