"""One ProblemSpec and one validate() for the command line, config files, studies and
the Python API; a frozen DesignProblem whose road is parsed once; nothing changes the
caller's problem."""
import copy
import math
from dataclasses import replace

import numpy as np
import pytest
from conftest import run_cli
from qcar.models import road as road_mod
from qcar.models.scenario import Scenario
from qcar.optimizer.errors import UsageError

SHORT_SC = {"duration_s": 0.5, "lead_in_s": 0.2}


def study_text(optimize_table: str) -> str:
    return ('kind = "optimize"\n[scenario]\nduration_s = 0.5\nlead_in_s = 0.2\n'
            "[optimize]\n" + optimize_table)


# ------------------------------------------------------------------ one validation everywhere
# (front-end form, what the error must name). Each is given to the CLI, a --config file, a
# study's [optimize] table and the Python API; all four must reject it, naming the same thing.
BAD = [
    ("limits", {"bogus": 0.01}, ["bogus"]),
    ("method", "shootin", ["shootin", "did you mean 'shooting'"]),
    ("objective", "weighted:wrms=1,jerk=2", ["jerk"]),
    ("design", ["b1", "m2"], ["m2"]),
    ("limits", {"susp_defl": -1.0}, ["susp_defl", "> 0"]),
    ("bounds", {"b2": [2000.0, 1000.0]}, ["b2", "LO must be < HI"]),
    # a cross-field rule: a K sigma limit is the stationary statistic's only
    ("sigma", 2.0, ["--sigma applies to --statistic stationary only"]),
]


def _toml_value(v):
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return repr(v)


def _toml(key, value):
    if isinstance(value, dict):
        return f"[{key}]\n" + "".join(f"{k} = {_toml_value(v)}\n" for k, v in value.items())
    return f"{key} = {_toml_value(value)}\n"


def _cli_args(key, value):
    if key == "limits":
        return [a for k, v in value.items() for a in ("--limit", f"{k}={v}")]
    if key == "bounds":
        return [a for k, v in value.items() for a in ("--bounds", f"{k}={v[0]}:{v[1]}")]
    if key == "design":
        return ["--design", ",".join(value)]
    return [f"--{key}", str(value)]


@pytest.mark.parametrize("key,value,needles", BAD)
def test_every_front_end_rejects_the_same_input(tmp_path, capsys, monkeypatch, key, value, needles):
    from qcar.optimizer.api import optimize
    from qcar.optimizer.study import load_study

    monkeypatch.chdir(tmp_path)
    messages = {}
    if key != "method":  # argparse's own choices reject a bad --method (exit 2, one line)
        code, _, err = run_cli(capsys, "optimize", *_cli_args(key, value), "--out", "o")
        assert code == 2
        messages["cli"] = err
    cfg = tmp_path / "c.toml"
    cfg.write_text(_toml(key, value))
    code, _, err = run_cli(capsys, "optimize", "--config", str(cfg), "--out", "o")
    assert code == 2
    messages["config"] = err
    st = tmp_path / "s.toml"
    st.write_text(study_text("").replace("[optimize]\n", "") + _toml(f"optimize.{key}", value)
                  if isinstance(value, dict) else study_text(_toml(key, value)))
    with pytest.raises(UsageError) as exc:
        load_study(st)
    messages["study"] = str(exc.value)
    with pytest.raises(UsageError) as exc:
        optimize(scenario=Scenario(**SHORT_SC), **{key: value})
    messages["api"] = str(exc.value)
    for where, msg in messages.items():
        assert len(msg.strip().splitlines()) == 1, (where, msg)
        for n in needles:
            assert n in msg, (where, n, msg)
    assert not (tmp_path / "o").exists()


def test_a_study_accepts_a_weighted_objective_as_the_cli_does(tmp_path):
    from qcar.optimizer.study import load_study

    st = tmp_path / "s.toml"
    st.write_text(study_text('objective = "weighted:wrms=1,tire-load=0.001"\n'))
    study = load_study(st)
    assert study.optimize["objective"] == "weighted:wrms=1,tire-load=0.001"


def test_a_study_rejects_unknown_optimize_keys_with_the_nearest(tmp_path):
    from qcar.optimizer.study import load_study

    st = tmp_path / "s.toml"
    st.write_text(study_text('objectiv = "wrms"\n'))
    with pytest.raises(UsageError, match="unknown key 'objectiv'.*did you mean 'objective'"):
        load_study(st)


def test_the_explicit_command_line_model_wins_over_the_config(tmp_path):
    from qcar.optimizer.cli import build_parser
    from qcar.optimizer.commands.optimize import read_spec

    cfg = tmp_path / "c.toml"
    cfg.write_text('model = "qc2"\n[scenario]\nduration_s = 0.5\nlead_in_s = 0.2\n')
    args = build_parser().parse_args(["optimize", "--config", str(cfg), "--model", "seat3"])
    spec, _ = read_spec(args)
    assert spec.model == "seat3"
    args = build_parser().parse_args(["optimize", "--config", str(cfg)])
    spec, _ = read_spec(args)
    assert spec.model == "qc2"  # without --model, the file decides


def test_spec_keys_are_declared_once():
    from qcar.optimizer.config import load  # noqa: F401  (the config reads the same keys)
    from qcar.optimizer.spec import ProblemSpec
    from qcar.optimizer.study.config import OPTIMIZE_KEYS

    assert set(OPTIMIZE_KEYS) <= set(ProblemSpec.keys())
    assert {"objective", "design", "bounds", "limits", "method"} <= set(OPTIMIZE_KEYS)
    assert "model" not in OPTIMIZE_KEYS  # a study names its model at the top level


# ------------------------------------------------------------------ frozen problem, road parsed once
def test_the_problem_is_frozen_and_optimize_leaves_it_unchanged():
    from conftest import problem_of
    from qcar.optimizer.driver import optimize

    prob = problem_of(scenario=Scenario(**SHORT_SC), limits={"susp_defl": 0.02})
    with pytest.raises(AttributeError):
        prob.limits = {}
    before = (copy.deepcopy(prob.limits), copy.deepcopy(prob.limit_source), copy.deepcopy(prob.bounds))
    res = optimize(prob, method="shooting")
    assert (prob.limits, prob.limit_source, prob.bounds) == before
    # the result's problem holds the caller's limits, plus the one-sided lift-off hard limit
    # (1/1.001, added by the driver to a copy, never to the caller's problem)
    assert {k: v for k, v in res.problem.limits.items() if k != "lift_off"} == prob.limits
    assert res.problem.limits["lift_off"] == pytest.approx(1.0 / 1.001, rel=1e-12)


def test_pareto_leaves_the_callers_problem_unchanged():
    from conftest import problem_of
    from qcar.optimizer import pareto
    from qcar.optimizer.collocation import Grid

    prob = problem_of(scenario=Scenario(duration_s=0.4, lead_in_s=0.2))
    before = (dict(prob.limits), dict(prob.limit_source))
    lo = prob.nominal["susp_defl_rms"]
    pareto.compute(prob, "susp_defl_rms", 2, (lo, 1.2 * lo), Grid(intervals_per_s=50), jobs=1)
    assert (prob.limits, prob.limit_source) == before


def _profile(tmp_path):
    x = np.linspace(0.0, 60.0, 601)
    z = 0.01 * np.sin(2 * math.pi * x / 7.0)
    f = tmp_path / "road.csv"
    f.write_text("x,z\n" + "".join(f"{a:.6g},{b:.6g}\n" for a, b in zip(x, z)))
    return f


@pytest.fixture
def count_reads(monkeypatch):
    calls = {"csv": 0, "harmonics": 0}
    real_read = road_mod.read_profile
    real_build = road_mod.ISO8608Road._build_harmonics

    def read(*a, **k):
        calls["csv"] += 1
        return real_read(*a, **k)

    def build(self):
        calls["harmonics"] += 1
        return real_build(self)

    monkeypatch.setattr(road_mod, "read_profile", read)
    monkeypatch.setattr(road_mod.ISO8608Road, "_build_harmonics", build)
    return calls


def test_a_csv_road_is_read_once_per_simulate(tmp_path, capsys, count_reads):
    f = _profile(tmp_path)
    code, _, err = run_cli(capsys, "simulate", "--road", f"csv:{f}", "--duration", "1", "--lead-in", "0",
                           "--out", str(tmp_path / "o"))
    assert code == 0, err
    assert count_reads["csv"] == 1


def test_a_csv_road_is_read_once_per_shooting_optimize(tmp_path, capsys, count_reads):
    f = _profile(tmp_path)
    code, _, err = run_cli(capsys, "optimize", "--method", "shooting", "--road", f"csv:{f}",
                           "--duration", "1", "--lead-in", "0", "--out", str(tmp_path / "o"))
    assert code in (0, 1), err
    assert count_reads["csv"] == 1


def test_iso_harmonics_are_built_once_per_simulate(tmp_path, capsys, count_reads):
    code, _, err = run_cli(capsys, "simulate", "--duration", "1", "--lead-in", "0.5",
                           "--out", str(tmp_path / "o"))
    assert code == 0, err
    assert count_reads["harmonics"] == 1


def test_cached_road_is_the_same_road():
    """The cache changes nothing: a fresh parse gives the same heights, and the scenario
    still compares and records by its fields only."""
    sc = Scenario(**SHORT_SC)
    r1 = sc.make_road()
    assert sc.make_road() is r1
    fresh = road_mod.parse(sc.road, sc.seed)
    x = np.linspace(-5, 20, 301)
    np.testing.assert_array_equal(r1.height(x), fresh.height(x))
    assert sc == Scenario(**SHORT_SC) and "_road" not in sc.to_dict()


def test_sigma_is_checked_by_validate_with_the_statistic():
    """The one rule, in ProblemSpec.validate: a K with the record statistic is an error (also
    K = 3, the stationary default); the stationary statistic takes K = 3 unless given."""
    from qcar.optimizer.spec import ProblemSpec

    for k in (2.0, 3.0):
        with pytest.raises(UsageError, match="--sigma applies to --statistic stationary only"):
            ProblemSpec(sigma=k).validate()
    assert ProblemSpec(statistic="stationary").validate().sigma == 3.0
    assert ProblemSpec(statistic="stationary", sigma=2).validate().sigma == 2.0
    with pytest.raises(UsageError, match="--sigma"):
        ProblemSpec(statistic="stationary", sigma=0).validate()
    # a validated record spec, changed and validated again (load cases do so), stays valid
    spec = ProblemSpec(scenario=dict(SHORT_SC)).validate()
    assert replace(spec, aggregate="mean").validate().sigma is None
