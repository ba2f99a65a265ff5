"""Property-based fuzzing of the Python API's input contract.

Hypothesis draws one bad argument at a time (a wrong type or a value out of
range) for every API function, and every call must keep the README's promise:
a :class:`qcar.UsageError` with a one-line message, raised before any work,
never another exception. The work itself (the simulation, the problem's
resolution and solve, the sweep, the study file's loading) is replaced by a
sentinel that fails the example when a bad value gets that far; the
well-formed calls below check that the sentinel is reached, so these tests
can fail.
"""
from __future__ import annotations

import math

import pytest

hypothesis = pytest.importorskip("hypothesis")

from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from qcar.optimizer import api  # noqa: E402

import qcar  # noqa: E402

FAST = settings(max_examples=40, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])

SHORT = {"duration_s": 0.5, "lead_in_s": 0.2}


class Reached(BaseException):
    """A call got past every check to the work: the argument was accepted."""


def _reached(*args, **kwargs):
    raise Reached


@pytest.fixture
def no_work(monkeypatch):
    """Every API function stops at its first piece of real work."""
    import qcar.optimizer.study as study

    monkeypatch.setattr(api, "_simulate", _reached)
    monkeypatch.setattr(api, "resolve", _reached)
    monkeypatch.setattr(api, "run_driver", _reached)
    monkeypatch.setattr(study, "load_study", _reached)
    monkeypatch.setattr(study, "run_study", _reached)


def _parses(text: str) -> bool:
    try:
        return math.isfinite(float(text))
    except ValueError:
        return False


# --------------------------------------------------------------------------- bad values
WORDS = st.text(st.characters(codec="utf-8", exclude_categories=("Cs", "Cc")), max_size=12)
#: Text that is no number (a number in quotes may be read as one).
NOT_NUMERIC = WORDS.filter(lambda s: not _parses(s))
NOT_MAPPING = st.one_of(st.integers(), st.floats(), NOT_NUMERIC, st.lists(st.integers(), max_size=3),
                        st.booleans(), st.tuples(st.integers(), st.integers()))
NOT_STRING = st.one_of(st.integers(), st.floats(), st.booleans(), st.lists(WORDS, max_size=2),
                       st.dictionaries(WORDS, st.integers(), max_size=2))
NOT_NUMBER = st.one_of(NOT_NUMERIC, st.booleans(), st.lists(st.integers(), min_size=1, max_size=2),
                       st.dictionaries(WORDS, st.integers(), min_size=1, max_size=2),
                       st.sampled_from([math.nan, math.inf, -math.inf]))
NOT_POSITIVE = st.one_of(NOT_NUMBER, st.floats(max_value=0.0, allow_nan=False), st.integers(max_value=0))
NOT_WHOLE = st.one_of(NOT_NUMERIC, st.booleans(), st.floats().filter(lambda x: not float(x).is_integer()),
                      st.lists(st.integers(), max_size=2))


def unknown(valid) -> st.SearchStrategy:
    """A name that is not one of ``valid``."""
    return WORDS.filter(lambda s: s not in valid)


SCENARIO_BAD = {
    "road": st.one_of(NOT_STRING, st.sampled_from(["", "iso8608:Q", "bump:h=-1", "sine", "nope:1"])),
    "speed_kmh": NOT_POSITIVE,
    "duration_s": NOT_POSITIVE,
    "dt": NOT_POSITIVE,
    "lead_in_s": st.one_of(NOT_NUMBER, st.floats(max_value=-1e-9, allow_nan=False)),
    "seed": st.one_of(NOT_WHOLE, st.integers(max_value=-1)),
}

#: Arguments of simulate(), optimize() and pareto() alike: (name -> bad values).
COMMON_BAD = {
    "model": st.one_of(NOT_STRING, unknown(qcar.MODELS)),
    "parameters": st.one_of(
        NOT_MAPPING,
        st.dictionaries(st.sampled_from(["k2", "b1", "ms"]), NOT_NUMBER, min_size=1, max_size=2),
        st.dictionaries(unknown(("mp", "ms", "mu", "k1", "k2", "kt", "b1", "b2", "bt", "rattle_space",
                                 "seat_rattle_space")), st.just(1.0), min_size=1, max_size=1),
        st.fixed_dictionaries({"rattle_space": NOT_POSITIVE})),
    "scenario": st.one_of(NOT_MAPPING, st.dictionaries(unknown(api.SCENARIO_FIELDS), st.just(1.0),
                                                       min_size=1, max_size=1)),
}

PROBLEM_BAD = {
    "objective": st.one_of(NOT_STRING, unknown(("wrms", "vdv", "rms", "tire-load")).filter(
        lambda s: not s.startswith("weighted:"))),
    "design": st.one_of(st.integers(), st.floats(), st.booleans(), st.lists(st.integers(), min_size=1),
                        st.sampled_from(["", ",", "b1,b1", "bogus", "b1,,k2"])),
    "bounds": st.one_of(NOT_MAPPING, st.fixed_dictionaries({"b1": st.one_of(
        NOT_NUMERIC, st.integers(), st.tuples(st.floats(1.0, 10.0), st.floats(-10.0, 1.0)),
        st.tuples(NOT_NUMBER, st.just(1.0)))})),
    "limits": st.one_of(NOT_MAPPING,
                        st.fixed_dictionaries({"susp_defl": st.one_of(NOT_NUMBER, st.floats(max_value=0.0))}),
                        st.dictionaries(unknown(("susp_defl", "seat_defl", "tire_load", "susp_defl_rms",
                                                 "seat_defl_rms", "tire_load_rms")), st.just(0.1),
                                        min_size=1, max_size=1)),
    "grid": st.one_of(NOT_MAPPING,
                      st.fixed_dictionaries({"degree": st.one_of(NOT_WHOLE, st.integers(-5, 0),
                                                                 st.integers(10, 100))}),
                      st.fixed_dictionaries({"intervals_per_s": st.one_of(NOT_NUMBER, st.floats(-1e3, 0.5))}),
                      st.dictionaries(unknown(("degree", "intervals_per_s")), st.just(1), min_size=1,
                                      max_size=1)),
}

OPTIMIZE_BAD = {
    "method": st.one_of(NOT_STRING, unknown(("collocation", "shooting"))),
    "statistic": st.one_of(NOT_STRING, unknown(("record", "stationary"))),
    "sigma": st.one_of(st.floats(), st.integers(), NOT_NUMBER),  # any K with the record statistic
    "validate": st.one_of(NOT_WHOLE, st.integers(max_value=-1), st.integers(min_value=1001)),
    "scenarios": st.one_of(st.integers(), NOT_NUMERIC, st.just([]), st.lists(st.integers(), min_size=1),
                           st.just({"road": "iso8608:C"})),
    "aggregate": st.one_of(NOT_STRING, WORDS.filter(lambda s: s != "mean")),
}

PARETO_BAD = {
    "tradeoff": st.one_of(NOT_STRING, unknown(("susp_defl", "seat_defl", "tire_load", "susp_defl_rms",
                                               "seat_defl_rms", "tire_load_rms"))),
    "points": st.one_of(NOT_WHOLE, st.integers(max_value=1), st.integers(min_value=1001)),
    "range": st.one_of(st.integers(), NOT_NUMERIC, st.tuples(st.floats(0.02, 1.0), st.floats(0.0, 0.02)),
                       st.tuples(st.floats(max_value=0.0), st.just(1.0)),
                       st.tuples(NOT_NUMBER, st.just(1.0))),
    "jobs": st.one_of(st.integers(max_value=0), NOT_WHOLE, st.floats()),
}

STUDY_BAD = {
    "path": st.one_of(st.none(), st.integers(), st.floats(), st.lists(WORDS, max_size=2), st.booleans()),
    "out": st.one_of(st.integers(), st.floats(), st.lists(WORDS, max_size=2), st.booleans()),
    "jobs": st.one_of(st.integers(max_value=0), NOT_WHOLE, st.floats()),
    "scheduler": st.one_of(st.integers(), st.floats(), st.lists(WORDS, max_size=2), st.booleans()),
    "resume": st.one_of(st.integers(), WORDS, st.none()),
    "quiet": st.one_of(st.integers(), WORDS, st.none()),
}


def one_bad(table: dict) -> st.SearchStrategy:
    """(argument name, one bad value) from ``table``."""
    return st.sampled_from(sorted(table)).flatmap(lambda k: table[k].map(lambda v: (k, v)))


def _must_reject(call, kwargs):
    with pytest.raises(qcar.UsageError) as exc:
        call(**kwargs)
    msg = str(exc.value)
    assert msg.strip() and "\n" not in msg.strip(), msg


# --------------------------------------------------------------------------- the sentinel works
@pytest.mark.parametrize("call", [
    lambda: qcar.simulate(**SHORT),
    lambda: qcar.optimize(**SHORT),
    lambda: qcar.pareto("susp_defl", points=2, **SHORT),
    lambda: qcar.run_study("study.toml"),
])
def test_a_well_formed_call_reaches_the_work(no_work, call):
    with pytest.raises(Reached):
        call()


# --------------------------------------------------------------------------- the fuzz
@FAST
@given(bad=st.one_of(one_bad(COMMON_BAD), one_bad(SCENARIO_BAD)))
def test_fuzz_simulate_rejects_bad_arguments(no_work, bad):
    _must_reject(qcar.simulate, {**SHORT, bad[0]: bad[1]})


@FAST
@given(bad=st.one_of(one_bad(COMMON_BAD), one_bad(SCENARIO_BAD), one_bad(PROBLEM_BAD),
                     one_bad(OPTIMIZE_BAD)))
def test_fuzz_optimize_rejects_bad_arguments(no_work, bad):
    _must_reject(qcar.optimize, {**SHORT, bad[0]: bad[1]})


@FAST
@given(bad=st.one_of(one_bad(COMMON_BAD), one_bad(PROBLEM_BAD), one_bad(PARETO_BAD)))
def test_fuzz_pareto_rejects_bad_arguments(no_work, bad):
    kwargs = {"tradeoff": "susp_defl", "points": 2, **SHORT, bad[0]: bad[1]}
    _must_reject(qcar.pareto, kwargs)


@FAST
@given(bad=one_bad(STUDY_BAD))
def test_fuzz_run_study_rejects_bad_arguments(no_work, bad):
    _must_reject(qcar.run_study, {"path": "study.toml", bad[0]: bad[1]})


@FAST
@given(keys=st.dictionaries(WORDS.filter(lambda s: s not in api.SCENARIO_FIELDS), st.just(1.0),
                            min_size=1, max_size=1))
def test_fuzz_unknown_keyword_arguments_are_rejected(no_work, keys):
    _must_reject(qcar.simulate, {**SHORT, **keys})


@pytest.fixture(scope="module")
def short_sim():
    return qcar.simulate(duration_s=0.2, lead_in_s=0.1)


@FAST
@given(signals=st.one_of(WORDS, st.integers(), st.just(()), st.lists(st.integers(), min_size=1),
                         st.lists(WORDS, min_size=1, max_size=3)))
def test_fuzz_plot_rejects_unknown_signals(short_sim, signals):
    names = [signals] if isinstance(signals, str) else signals
    hypothesis.assume(not (isinstance(names, list) and names and all(n in short_sim.signals for n in names)))
    with pytest.raises(qcar.UsageError):
        short_sim.plot(signals)
