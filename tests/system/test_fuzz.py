"""Property-based fuzzing of the command line's exit-status contract (issue 11).

Hypothesis draws option values, road specs, CSV records and TOML documents
(study files and ``--config`` files), hostile and valid alike, and every run
must keep the README's promise:

* exit 0, and the result folder is complete; or
* exit 2 with exactly one line on stderr and nothing written; or
* exit 1 with exactly one line on stderr (an overflowed or infeasible result)
  and nothing written unless it is an optimisation's own infeasible record;
* never a traceback, never an ``internal error``.

``qcar simulate`` and ``qcar comfort`` run for real (the default profile writes
no plots of a valid simulation; the ``slow`` profile does). For ``qcar optimize``,
``qcar pareto`` and ``qcar study`` the default profile stops at the solver or
case runner (a sentinel): everything a user can get wrong is checked before
that point, which is what the contract is about; the ``slow`` profile runs the
study cases for real too, with many more examples.

The default run takes well under a minute; ``python -m pytest -m slow
tests/system/test_fuzz.py`` runs the long profile.
"""
from __future__ import annotations

import math
import tempfile
from pathlib import Path

import pytest
from conftest import run_cli

hypothesis = pytest.importorskip("hypothesis")
tomli_w = pytest.importorskip("tomli_w")

from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

FAST = settings(max_examples=25, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
LONG = settings(max_examples=400, deadline=None, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])


class Reached(BaseException):
    """The run got past every check to the expensive work (a valid input). A
    BaseException, so that the CLI's "internal error" handler does not catch it."""


# --------------------------------------------------------------------------- value strategies
#: Numbers a careless user types: valid ones, zero, negatives, huge, tiny, non-finite.
NUMBER_TEXT = st.one_of(
    st.sampled_from(["0", "-1", "1e300", "-1e300", "1e-300", "nan", "inf", "-inf", "", " ", "abc",
                     "1,5", "0x10", "true", "1e9", "1e-9", "5", "40", "0.001", "0.5", "1"]),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-10**12, 10**12).map(str),
)

ROAD_CLASS = st.sampled_from(list("ABCDEFGH") + ["", "Q", "c", "AB", "1"])
ROAD_FIELD = st.sampled_from(["h", "l", "a", "wl", "nmin", "nmax", "dn", "q", ""])


@st.composite
def road_spec(draw) -> str:
    kind = draw(st.sampled_from(["iso8608", "bump", "step", "sine", "csv", "", "ISO8608", "wave"]))
    if kind.lower() == "iso8608":
        head = f"{kind}:{draw(ROAD_CLASS)}"
    else:
        head = f"{kind}:"
    fields = draw(st.lists(st.tuples(ROAD_FIELD, NUMBER_TEXT), max_size=3))
    sep = "," if kind.lower() == "iso8608" else ""
    body = ",".join(f"{k}={v}" for k, v in fields)
    if kind == "csv":
        return head + draw(st.sampled_from(["", "/nonexistent.csv", "ROAD_CSV"]))
    return head + (sep if body and sep else "") + body


OPTION_VALUES = {
    "--road": road_spec(),
    "--speed": NUMBER_TEXT,
    "--duration": NUMBER_TEXT,
    "--seed": NUMBER_TEXT,
    "--dt": NUMBER_TEXT,
    "--lead-in": NUMBER_TEXT,
    "--set": st.tuples(st.sampled_from(["b1", "b2", "k1", "k2", "kt", "bt", "mp", "ms", "mu", "x", ""]),
                       NUMBER_TEXT).map(lambda t: f"{t[0]}={t[1]}"),
    "--model": st.sampled_from(["seat3", "qc2", "seat4", ""]),
}


def _rows_text(rows: list[list[float | str]]) -> str:
    return "".join(",".join(str(c) for c in r) + "\n" for r in rows)


CELL = st.one_of(st.floats(allow_nan=True, allow_infinity=True, width=64),
                 st.sampled_from(["", "x", "1e400", "-0", " 1"]),
                 st.integers(-5, 5))


@st.composite
def csv_text(draw, columns=("t", "a")) -> str:
    """A CSV record: sometimes well-formed and uniformly sampled, often not."""
    header = draw(st.one_of(st.just(list(columns)), st.lists(st.sampled_from(["t", "a", "x", "z", "", "t"]),
                                                               max_size=3)))
    if draw(st.booleans()):
        n = draw(st.integers(0, 600))
        dt = draw(st.sampled_from([0.001, 0.002, 0.01, 1e-6, 1.0]))
        amp = draw(st.sampled_from([0.0, 1.0, 1e-300, 1e200, 1e308]))
        rows = [[i * dt] + [amp * math.sin(8 * math.pi * i * dt)] * (len(header) - 1) for i in range(n)]
    else:
        rows = draw(st.lists(st.lists(CELL, min_size=0, max_size=4), max_size=8))
    return _rows_text([header] + rows)


# --------------------------------------------------------------------------- the contract
def check_contract(rc: int, err: str, work: Path, out: Path, before: set[str], allow_record: bool = False):
    """Exit 0/1/2 with the README's promises about stderr and written files."""
    assert rc in (0, 1, 2), (rc, err)
    assert "Traceback" not in err, err
    assert "internal error" not in err, err
    after = {str(p.relative_to(work)) for p in work.rglob("*")}
    new = after - before
    if rc == 0:
        return
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    if rc == 2 or not allow_record:
        assert not new, (rc, err, sorted(new))  # nothing written, not even hidden staging or locks
    else:  # an optimisation's infeasible or failed record: a complete folder, nothing beside it
        assert all(n == out.name or n.startswith(out.name + "/") for n in new), sorted(new)


def _simulate_case(capsys, opts):
    with tempfile.TemporaryDirectory() as d:
        work = Path(d)
        (work / "road.csv").write_text("x,z\n0,0\n1000,0.01\n")
        out = work / "o"
        argv = ["simulate"]
        for opt, val in opts:
            argv += [opt, val.replace("ROAD_CSV", str(work / "road.csv"))]
        # keep the valid runs short unless a duration was drawn
        if not any(o == "--duration" for o, _ in opts):
            argv += ["--duration", "0.5"]
        if not any(o == "--lead-in" for o, _ in opts):
            argv += ["--lead-in", "0.2"]
        argv += ["--out", str(out)]
        before = {str(p.relative_to(work)) for p in work.rglob("*")}
        rc, _, err = run_cli(capsys, *argv)
        check_contract(rc, err, work, out, before)
        if rc == 0:
            assert (out / "metrics.json").is_file() and (out / "timeseries.csv").is_file()


SIM_OPTS = st.lists(st.sampled_from(sorted(OPTION_VALUES)).flatmap(
    lambda o: OPTION_VALUES[o].map(lambda v: (o, v))), max_size=4)


@FAST
@given(opts=SIM_OPTS)
def test_fuzz_simulate_options(capsys, monkeypatch, opts):
    from qcar.optimizer.commands import simulate as simulate_cmd

    # the seven plots of a valid run (about 1 s each) are left to the long profile
    monkeypatch.setattr(simulate_cmd, "write_plots", lambda *a, **k: None)
    _simulate_case(capsys, opts)


@FAST
@given(text=csv_text(), column=st.sampled_from([None, "a", "z", ""]), as_json=st.booleans())
def test_fuzz_comfort_records(capsys, text, column, as_json):
    with tempfile.TemporaryDirectory() as d:
        work = Path(d)
        f = work / "rec.csv"
        f.write_text(text)
        argv = ["comfort", str(f)] + ([] if column is None else ["--column", column])
        argv += ["--json"] if as_json else []
        before = {str(p.relative_to(work)) for p in work.rglob("*")}
        rc, _, err = run_cli(capsys, *argv)
        check_contract(rc, err, work, work / "none", before)


@FAST
@given(text=csv_text(columns=("x", "z")))
def test_fuzz_csv_roads(capsys, text):
    with tempfile.TemporaryDirectory() as d:
        work = Path(d)
        (work / "p.csv").write_text(text)
        out = work / "o"
        before = {str(p.relative_to(work)) for p in work.rglob("*")}
        rc, _, err = run_cli(capsys, "simulate", "--road", f"csv:{work / 'p.csv'}", "--speed", "1",
                             "--duration", "0.5", "--lead-in", "0", "--out", str(out))
        check_contract(rc, err, work, out, before)


# --------------------------------------------------------------------------- TOML documents
SCALAR = st.one_of(st.booleans(), st.integers(-10**6, 10**19 - 1), st.floats(allow_nan=True),
                   st.sampled_from(["", "wrms", "vdv", "iso8608:C", "step:h=0.05", "b2", "collocation",
                                    "shooting", "lhs", "grid", "x"]))
VALUE = st.one_of(SCALAR, st.lists(SCALAR, max_size=3))
SCENARIO_KEYS = ["road", "speed_kmh", "duration_s", "seed", "dt", "lead_in_s", "speed"]
PARAM_KEYS = ["b1", "b2", "k1", "k2", "kt", "ms", "mx"]
LIMIT_KEYS = ["susp_defl", "seat_defl", "tire_load", "tire_load_rms", "bogus"]


def _table(keys, values=VALUE):
    return st.dictionaries(st.sampled_from(keys), values, max_size=3)


@st.composite
def study_doc(draw) -> dict:
    doc: dict = {}
    kind = draw(st.sampled_from(["grid", "variation", "sample", "optimize", "pareto", "gird", None]))
    if kind is not None:
        doc["kind"] = kind
    if draw(st.booleans()):
        doc["model"] = draw(st.sampled_from(["seat3", "qc2", "seat4", 3]))
    if draw(st.booleans()):
        doc["name"] = draw(st.sampled_from(["ok", "../up", "a b", "", "x" * 3]))
    doc["scenario"] = {"duration_s": 0.5, "lead_in_s": 0.2, **draw(_table(SCENARIO_KEYS))}
    if draw(st.booleans()):
        doc["parameters"] = draw(_table(PARAM_KEYS))
    if kind in ("grid", "variation", "optimize", None) and draw(st.booleans()):
        doc["vary"] = draw(st.lists(st.fixed_dictionaries(
            {"name": st.sampled_from(PARAM_KEYS + SCENARIO_KEYS)},
            optional={"values": st.lists(SCALAR, max_size=3), "extra": SCALAR}), max_size=2))
    if kind == "sample":
        doc["n"] = draw(st.one_of(st.integers(-1, 6), st.just(10**9), SCALAR))
        doc["ranges"] = draw(st.dictionaries(st.sampled_from(PARAM_KEYS + ["seed", "road"]),
                                             st.lists(SCALAR, max_size=3), max_size=2))
    if kind in ("optimize", "pareto") or draw(st.booleans()):
        doc["optimize"] = draw(st.fixed_dictionaries({}, optional={
            "objective": SCALAR, "design": VALUE, "method": SCALAR,
            "limits": _table(LIMIT_KEYS, SCALAR), "bounds": _table(PARAM_KEYS)}))
    if kind == "pareto":
        doc["pareto"] = draw(st.fixed_dictionaries({}, optional={
            "tradeoff": st.sampled_from(LIMIT_KEYS), "points": SCALAR, "range": VALUE}))
    if draw(st.booleans()):
        doc[draw(st.sampled_from(["batch", "speeed", "seed", "method"]))] = draw(SCALAR)
    return doc


def _toml(doc: dict) -> str:
    try:
        return tomli_w.dumps(doc)
    except Exception:  # something TOML cannot hold (nan keys, mixed arrays): write it broken
        return "kind = \"grid\n"


def _study_case(capsys, monkeypatch, doc, real: bool):
    from qcar.optimizer.study import run as run_mod

    if not real:
        def reached(*a, **k):
            raise Reached

        monkeypatch.setattr(run_mod, "_run_cases_into", reached)
    import qcar.optimizer.driver as driver
    import qcar.optimizer.study.pareto as pareto_study

    def no_front(*a, **k):
        raise Reached

    monkeypatch.setattr(pareto_study, "compute_front", no_front)
    monkeypatch.setattr(driver, "optimize", no_front)  # optimize-study cases become error rows
    # stopped before the cases: the lock is released, nothing is left
    _toml_case(capsys, doc, lambda f, out: ["study", str(f), "--out", str(out), "--quiet", "--jobs", "1"],
               clean_at_reached=not real)


def _toml_case(capsys, doc, argv_of, clean_at_reached=True):
    """Write ``doc`` as TOML, run ``argv_of(file, out)`` and check the contract; a run
    that reaches the expensive work (:class:`Reached`) must have cleaned up after itself."""
    with tempfile.TemporaryDirectory() as d:
        work = Path(d)
        f = work / "doc.toml"
        f.write_text(_toml(doc))
        out = work / "o"
        before = {str(p.relative_to(work)) for p in work.rglob("*")}
        try:
            rc, _, err = run_cli(capsys, *argv_of(f, out))
        except Reached:
            if clean_at_reached:
                assert {str(p.relative_to(work)) for p in work.rglob("*")} == before
            return
        check_contract(rc, err, work, out, before)


@FAST
@given(doc=study_doc())
def test_fuzz_study_files(capsys, monkeypatch, doc):
    _study_case(capsys, monkeypatch, doc, real=False)


@st.composite
def config_doc(draw) -> dict:
    doc = draw(st.fixed_dictionaries({}, optional={
        "model": st.sampled_from(["seat3", "qc2", "x", 1]), "objective": SCALAR, "design": VALUE,
        "method": SCALAR, "scenario": _table(SCENARIO_KEYS), "parameters": _table(PARAM_KEYS),
        "bounds": _table(PARAM_KEYS), "limits": _table(LIMIT_KEYS, SCALAR),
        "grid": _table(["intervals_per_s", "degree", "rate"]), "pareto": _table(["tradeoff", "points"])}))
    return doc


@FAST
@given(doc=config_doc(), cmd=st.sampled_from([["optimize"], ["pareto", "--tradeoff", "susp_defl"]]))
def test_fuzz_optimize_configs(capsys, monkeypatch, doc, cmd):
    from qcar.optimizer import driver, pareto

    def reached(*a, **k):
        raise Reached

    monkeypatch.setattr(driver, "optimize", reached)
    monkeypatch.setattr(pareto, "compute", reached)
    # a valid problem reaches the solver; its staging folder and lock are gone again
    _toml_case(capsys, doc, lambda f, out: [*cmd, "--config", str(f), "--duration", "0.5",
                                            "--lead-in", "0.2", "--out", str(out)])


# --------------------------------------------------------------------------- numbers, nesting, empty values
#: Valid documents (each reaches the work: test_the_number_fuzz_bases_are_valid) whose every
#: number the fuzz below replaces by its quoted text or a boolean.
SHORT_SCENARIO = {"speed_kmh": 40, "duration_s": 0.5, "lead_in_s": 0.2, "dt": 0.001, "seed": 1}
LOAD_CASE = {"road": "iso8608:C", "speed_kmh": 30, "weight": 2.0, "parameters": {"mp": 80.0},
             "limits": {"susp_defl": 0.05}}
CONFIG_BASES = {
    "record": {"scenario": SHORT_SCENARIO, "parameters": {"k2": 20000.0}, "limits": {"susp_defl": 0.05},
               "bounds": {"b2": [400.0, 4000.0]}, "grid": {"intervals_per_s": 100.0, "degree": 3}},
    "stationary": {"statistic": "stationary", "sigma": 2.5, "scenario": SHORT_SCENARIO,
                   "limits": {"tire_load": 0.9}},
    "load cases": {"scenario": SHORT_SCENARIO, "scenarios": [LOAD_CASE]},
}
STUDY_BASES = {
    "grid": {"kind": "grid", "batch": 10, "scenario": SHORT_SCENARIO, "parameters": {"k2": 20000.0},
             "vary": [{"name": "b2", "values": [1000.0, 2000]}]},
    "sample": {"kind": "sample", "n": 3, "seed": 2, "scenario": SHORT_SCENARIO,
               "ranges": {"b2": [1000.0, 2000.0], "seed": [1, 4]}},
    "optimize": {"kind": "optimize", "scenario": SHORT_SCENARIO,
                 "optimize": {"limits": {"susp_defl": 0.05}, "bounds": {"b2": [400.0, 4000.0]},
                              "scenarios": [LOAD_CASE]}},
    "stationary": {"kind": "optimize", "scenario": SHORT_SCENARIO,
                   "optimize": {"statistic": "stationary", "sigma": 2.5}},
    "pareto": {"kind": "pareto", "scenario": SHORT_SCENARIO,
               "pareto": {"tradeoff": "susp_defl", "points": 3, "range": [0.01, 0.02],
                          "method": "collocation", "intervals_per_s": 100.0, "degree": 3}},
}


def _number_paths(doc, path=()):
    """Paths to every number of ``doc``, each with the key a message must name (the nearest
    table key; a [[vary]] value's field name)."""
    if isinstance(doc, dict):
        items = doc.items()
    elif isinstance(doc, list):
        items = enumerate(doc)
    else:
        if isinstance(doc, (int, float)) and not isinstance(doc, bool):
            keys = [k for k in path if isinstance(k, str)]
            yield path, (keys[-1] if keys[-1] != "values" else None)
        return
    for k, v in items:
        yield from _number_paths(v, (*path, k))


def _replaced(doc, path, value):
    import copy

    out = copy.deepcopy(doc)
    box = out
    for k in path[:-1]:
        box = box[k]
    box[path[-1]] = value
    return out


def _stop_the_work(monkeypatch):
    from qcar.optimizer import driver, pareto
    from qcar.optimizer.study import run as run_mod

    def reached(*a, **k):
        raise Reached

    for mod, name in ((driver, "optimize"), (pareto, "compute"), (run_mod, "_run_cases_into")):
        monkeypatch.setattr(mod, name, reached)
    import qcar.optimizer.pareto.methods as front_methods
    import qcar.optimizer.study.pareto as pareto_study

    monkeypatch.setattr(front_methods, "compute_front", reached)
    monkeypatch.setattr(pareto_study, "compute_front", reached)  # bound at its import


def _argv(kind, f, out):
    if kind == "config":
        return ["optimize", "--config", str(f), "--out", str(out)]
    return ["study", str(f), "--out", str(out), "--quiet", "--jobs", "1"]


@pytest.mark.parametrize("kind,name", [("config", n) for n in CONFIG_BASES]
                         + [("study", n) for n in STUDY_BASES])
def test_the_number_fuzz_bases_are_valid(capsys, monkeypatch, kind, name):
    """Guards the property below: every base document is valid, so its rejection is the number's."""
    _stop_the_work(monkeypatch)
    doc = (CONFIG_BASES if kind == "config" else STUDY_BASES)[name]
    assert list(_number_paths(doc))
    with tempfile.TemporaryDirectory() as d:
        f = Path(d) / "doc.toml"
        f.write_text(tomli_w.dumps(doc))
        with pytest.raises(Reached):
            run_cli(capsys, *_argv(kind, f, Path(d) / "o"))


@st.composite
def number_swap(draw):
    """A valid document with one number quoted (``"0.02"``, ``"5"``) or made a boolean."""
    kind = draw(st.sampled_from(["config", "study"]))
    bases = CONFIG_BASES if kind == "config" else STUDY_BASES
    doc = bases[draw(st.sampled_from(sorted(bases)))]
    path, key = draw(st.sampled_from(list(_number_paths(doc))))
    number = doc
    for k in path:
        number = number[k]
    value = draw(st.sampled_from([str(number), repr(number), f" {number}", True, False]))
    if key is None:  # a [[vary]] value: the message names the varied field
        key = doc["vary"][path[1]]["name"]
    return kind, _replaced(doc, path, value), key, value


@FAST
@given(case=number_swap())
def test_fuzz_a_quoted_number_or_boolean_is_exit_2_naming_the_key(capsys, monkeypatch, case):
    kind, doc, key, value = case
    _stop_the_work(monkeypatch)
    with tempfile.TemporaryDirectory() as d:
        work = Path(d)
        f = work / "doc.toml"
        f.write_text(tomli_w.dumps(doc))
        out = work / "o"
        before = {str(p.relative_to(work)) for p in work.rglob("*")}
        rc, _, err = run_cli(capsys, *_argv(kind, f, out))  # Reached (the work) fails the test
        assert rc == 2, (doc, err)
        check_contract(rc, err, work, out, before)
        assert key in err, (key, value, err)


NESTINGS = {
    "arrays": lambda n: "[" * n + "1" + "]" * n,
    "inline tables": lambda n: "{a = " * n + "1" + "}" * n,
}


@st.composite
def deep_toml(draw) -> str:
    """A TOML text nested deeper than 100 levels, under a drawn key, in one of four forms."""
    n = draw(st.one_of(st.integers(101, 300), st.sampled_from([1000, 5000])))
    key = draw(st.sampled_from(["x", "scenario", "parameters", "optimize", "vary", "design"]))
    form = draw(st.sampled_from(["arrays", "inline tables", "dotted keys", "table headers"]))
    head = draw(st.sampled_from(["", 'kind = "grid"\n']))
    if form == "dotted keys":
        body = key + ".a" * n + " = 1\n"
    elif form == "table headers":
        body = "[" + key + ".a" * n + "]\nx = 1\n"
    else:
        body = f"{key} = {NESTINGS[form](n)}\n"
    return head + body


@FAST
@given(text=deep_toml(), kind=st.sampled_from(["config", "study", "design", "start"]))
def test_fuzz_deep_nesting_is_exit_2(capsys, monkeypatch, text, kind):
    _stop_the_work(monkeypatch)
    with tempfile.TemporaryDirectory() as d:
        work = Path(d)
        f = work / "deep.toml"
        f.write_text(text)
        out = work / "o"
        argv = {"design": ["simulate", "--design", str(f), "--out", str(out)],
                "start": ["optimize", "--start", str(f), "--out", str(out)]}.get(kind) or _argv(kind, f, out)
        before = {str(p.relative_to(work)) for p in work.rglob("*")}
        rc, _, err = run_cli(capsys, *argv)
        check_contract(rc, err, work, out, before)
        assert rc == 2 and "nested deeper than 100 levels" in err, err


def _value_options() -> list[tuple[str, str]]:
    """(command, option) of every option that takes a value, read from the parser itself,
    so that an option added later is fuzzed too."""
    import argparse

    from qcar.optimizer.cli import build_parser

    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return [(cmd, a.option_strings[-1]) for cmd, p in sorted(sub.choices.items()) for a in p._actions
            if a.option_strings and a.nargs is None and a.option_strings[0] != "--help"
            and not isinstance(a, (argparse._StoreConstAction, argparse._VersionAction))]


VALUE_OPTIONS = _value_options()


def test_the_empty_value_fuzz_sees_every_option():
    assert {("simulate", "--design"), ("optimize", "--config"), ("optimize", "--start"),
            ("study", "--scheduler"), ("pareto", "--range"), ("optimize", "--starts")} <= set(VALUE_OPTIONS)


@FAST
@given(opt=st.sampled_from(VALUE_OPTIONS), blank=st.sampled_from(["", " ", "\t", "  "]),
       joined=st.booleans())
def test_fuzz_an_empty_option_value_is_exit_2(capsys, monkeypatch, opt, blank, joined):
    _stop_the_work(monkeypatch)
    cmd, option = opt
    with tempfile.TemporaryDirectory() as d:
        work = Path(d)
        (work / "s.toml").write_text('kind = "grid"\n[[vary]]\nname = "b2"\nvalues = [1000]\n')
        (work / "r.csv").write_text("t,a\n0,0\n0.001,0\n")
        head = {"study": [str(work / "s.toml")], "comfort": [str(work / "r.csv")]}.get(cmd, [])
        given_ = [f"{option}={blank}"] if joined else [option, blank]
        out = work / "o"
        before = {str(p.relative_to(work)) for p in work.rglob("*")}
        rc, _, err = run_cli(capsys, cmd, *head, *given_)
        check_contract(rc, err, work, out, before)
        assert rc == 2 and f"argument {option}" in err and "empty" in err, err


# --------------------------------------------------------------------------- the long profile
@pytest.mark.slow
@LONG
@given(opts=SIM_OPTS)
def test_fuzz_simulate_options_long(capsys, opts):
    _simulate_case(capsys, opts)


@pytest.mark.slow
@LONG
@given(doc=study_doc())
def test_fuzz_study_files_long(capsys, monkeypatch, doc):
    _study_case(capsys, monkeypatch, doc, real=True)
