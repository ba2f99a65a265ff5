"""Each rule has one definition: the front ends (command line, ``--config`` file, study file,
Python API) call it, and no module restates it."""
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]
SOURCES = {p: p.read_text() for folder in ("optimizer", "src") for p in sorted((ROOT / folder).rglob("*.py"))}


def _restating(pattern: str, allowed: tuple[str, ...] = ()) -> list[str]:
    """``file:line`` of every source line matching ``pattern`` outside ``allowed`` files."""
    rx = re.compile(pattern)
    return [f"{p.relative_to(ROOT)}:{i}" for p, text in SOURCES.items()
            if str(p.relative_to(ROOT)) not in allowed
            for i, line in enumerate(text.splitlines(), 1) if rx.search(line.split("#")[0])]


# ------------------------------------------------------------------ active within 0.1 %
def test_active_rule_boundaries():
    from qcar.optimizer.solution import ACTIVE_RTOL, is_active

    assert ACTIVE_RTOL == 1e-3
    assert is_active(0.02, 0.02) and is_active(0.0201, 0.02)  # at or beyond the limit
    assert is_active(0.02 * (1 - 0.0009), 0.02)  # 0.09 % below: active
    assert not is_active(0.02 * (1 - 0.0011), 0.02)  # 0.11 % below: not
    assert isinstance(is_active(1.0, 1.0), bool)


def test_active_rule_is_not_restated():
    assert _restating(r"1\s*-\s*1e-3|0\.999\b|BINDS_RTOL") == []


# ------------------------------------------------------------------ cross-field rules
# Each rule is given to every front end that can express it: the command line, a --config
# file, a study's [optimize] table and the Python API. Each must reject it before any work
# with one line, and the same sentence: the rule's one definition speaks for all of them.
SHORT = '[scenario]\nduration_s = 0.5\nlead_in_s = 0.2\n'
CROSS = {
    # id: (CLI options, --config text, study text, API keywords, what the message says)
    "method with the stationary statistic": (
        ["--statistic", "stationary", "--method", "shooting"],
        'statistic = "stationary"\nmethod = "shooting"\n',
        'kind = "optimize"\n[optimize]\nstatistic = "stationary"\nmethod = "shooting"\n',
        {"statistic": "stationary", "method": "shooting"},
        "--method applies to --statistic record only"),
    "a grid with the stationary statistic": (
        ["--statistic", "stationary", "--grid-rate", "100"],
        'statistic = "stationary"\n[grid]\nintervals_per_s = 100\n',
        None,  # a study's [optimize] table takes no grid
        {"statistic": "stationary", "grid": {"intervals_per_s": 100}},
        "set the collocation grid"),
    "a road without a stationary statistic": (
        ["--statistic", "stationary", "--road", "bump:h=0.05,l=0.5"],
        'statistic = "stationary"\n[scenario]\nroad = "bump:h=0.05,l=0.5"\n',
        'kind = "optimize"\n[scenario]\nroad = "bump:h=0.05,l=0.5"\n[optimize]\nstatistic = "stationary"\n',
        {"statistic": "stationary", "road": "bump:h=0.05,l=0.5"},
        "--statistic stationary needs an ISO 8608 road"),
    "aggregate without load cases": (
        None,  # no command-line option
        'aggregate = "max"\n' + SHORT,
        'kind = "optimize"\n' + SHORT + '[optimize]\naggregate = "max"\n',
        {"aggregate": "max", "duration_s": 0.5, "lead_in_s": 0.2},
        "aggregate applies to [[scenarios]] only"),
    "shooting over load cases": (
        None,
        'method = "shooting"\n' + SHORT + '[[scenarios]]\nspeed_kmh = 60.0\n',
        'kind = "optimize"\n' + SHORT
        + '[optimize]\nmethod = "shooting"\n[[optimize.scenarios]]\nspeed_kmh = 60.0\n',
        {"method": "shooting", "scenarios": [{"speed_kmh": 60.0}], "duration_s": 0.5, "lead_in_s": 0.2},
        "--method shooting takes one scenario"),
    "sigma with the record statistic": (
        ["--sigma", "2"] + ["--duration", "0.5", "--lead-in", "0.2"],
        "sigma = 2.0\n" + SHORT,
        'kind = "optimize"\n' + SHORT + "[optimize]\nsigma = 2.0\n",
        {"sigma": 2.0, "duration_s": 0.5, "lead_in_s": 0.2},
        "--sigma applies to --statistic stationary only"),
    "the stationary statistic of a nonlinear car": (
        ["--statistic", "stationary", "--design", "b2,b2_rebound"],
        'statistic = "stationary"\ndesign = ["b2", "b2_rebound"]\n',
        'kind = "optimize"\n[optimize]\nstatistic = "stationary"\ndesign = ["b2", "b2_rebound"]\n',
        {"statistic": "stationary", "design": ["b2", "b2_rebound"]},
        "--statistic stationary needs a linear car"),
    "validation seeds with the stationary statistic": (
        ["--statistic", "stationary", "--validate", "3"],
        None, None,  # --validate is an option of the run, not of the problem
        {"statistic": "stationary", "validate": 3},
        "--validate applies to --statistic record only"),
    "the active bound with the stationary statistic": (
        ["--statistic", "stationary", "--control", "active-bound:force_max=500"],
        'statistic = "stationary"\ncontrol = "active-bound:force_max=500"\n',
        'kind = "optimize"\n[optimize]\nstatistic = "stationary"\ncontrol = "active-bound"\n',
        {"statistic": "stationary", "control": "active-bound"},
        "a bound over one record has no stationary meaning"),
    "b2 as a design variable of a semi-active car": (
        ["--control", "skyhook", "--design", "b1,b2"],
        'control = "skyhook"\ndesign = ["b2"]\n',
        'kind = "optimize"\n[optimize]\ncontrol = "skyhook"\ndesign = "b2,k2"\n',
        {"control": "skyhook", "design": ("b2",)},
        "the controlled damper replaces b2"),
    "a control spec with c_min above c_max": (
        ["--control", "skyhook:c_min=5000"],
        'control = "skyhook:c_min=5000"\n',
        'kind = "optimize"\n[optimize]\ncontrol = "skyhook:c_min=5000"\n',
        {"control": "skyhook:c_min=5000"},
        "c_min must be <= c_max"),
}


def _core(message: str) -> str:
    """The rule's sentence, without the front end's prefixes (command, file, table)."""
    text = message.strip()
    for prefix in ("qcar optimize: error: ", "qcar optimize: "):
        text = text.removeprefix(prefix)
    return re.sub(r"^(\S+\.toml: )?(\[optimize\]: )?", "", text)


@pytest.mark.parametrize("rule", list(CROSS))
def test_every_front_end_states_a_cross_field_rule_alike(rule, tmp_path, monkeypatch, cli):
    from qcar.optimizer.study import load_study

    import qcar

    cli_args, config, study, api_kw, needle = CROSS[rule]
    monkeypatch.chdir(tmp_path)
    said = {}
    if cli_args is not None:
        code, _, err = cli("optimize", *cli_args, "--quiet", "--out", "o")
        assert code == 2, err
        said["cli"] = err
    if config is not None:
        (tmp_path / "c.toml").write_text(config)
        code, _, err = cli("optimize", "--config", "c.toml", "--quiet", "--out", "o")
        assert code == 2, err
        said["config"] = err
    if study is not None:
        (tmp_path / "s.toml").write_text(study)
        with pytest.raises(qcar.UsageError) as exc:
            load_study(tmp_path / "s.toml")
        said["study"] = str(exc.value)
    with pytest.raises(qcar.UsageError) as exc:
        qcar.optimize(**api_kw)
    said["api"] = str(exc.value)
    assert not (tmp_path / "o").exists()
    for where, msg in said.items():
        assert len(msg.strip().splitlines()) == 1 and needle in msg, (where, msg)
    assert len({_core(m) for m in said.values()}) == 1, said
    assert len(said) >= 2  # compared across front ends, not alone


# ------------------------------------------------------------------ method names
def test_method_names_are_declared_once():
    from qcar.optimizer import methods, spec
    from qcar.optimizer.cli import build_parser

    assert tuple(methods.METHODS) == spec.METHODS == (*spec.RECORD_METHODS, spec.STATIONARY_METHOD)
    parser = build_parser()
    sub = next(a for a in parser._actions if getattr(a, "choices", None) and "optimize" in a.choices)
    opt = next(a for a in sub.choices["optimize"]._actions if "--method" in a.option_strings)
    assert tuple(opt.choices) == spec.RECORD_METHODS
    assert _restating(r"[(\[]\s*[\"']collocation[\"'],\s*[\"']shooting[\"']",
                      ("optimizer/formulation/spec.py",)) == []


@pytest.mark.parametrize("statistic,method,cases,expect", [
    ("record", None, False, "collocation"), ("record", "shooting", False, "shooting"),
    ("stationary", None, False, "lyapunov"), ("stationary", "lyapunov", False, "lyapunov"),
    ("stationary", None, True, "lyapunov"), ("record", None, True, "collocation"),
    ("record", "lyapunov", False, "solves --statistic stationary only"),
    ("record", "shootin", False, "did you mean 'shooting'"),
    ("record", 5, False, "method must be a string"),
])
def test_one_method_rule_for_the_spec_and_the_driver(statistic, method, cases, expect):
    from qcar.optimizer.errors import UsageError
    from qcar.optimizer.spec import solving_method

    if expect in ("collocation", "shooting", "lyapunov"):
        assert solving_method(method, statistic, cases) == expect
    else:
        with pytest.raises(UsageError, match=re.escape(expect)):
            solving_method(method, statistic, cases)


# ------------------------------------------------------------------ one FrontSpec
PARETO_HEAD = 'kind = "pareto"\n' + SHORT
FRONT_BAD = {
    # id: (qcar pareto options, [pareto] lines, api.pareto keywords, what the message says)
    "one point": (["--points", "1"], "points = 1\n", {"points": 1}, "--points must be >= 2"),
    "a reversed range": (["--range", "0.02:0.01"], "range = [0.02, 0.01]\n", {"range": (0.02, 0.01)},
                         "LO must be < HI"),
    "an unknown method": (None, 'method = "bogus"\n', {"method": "bogus"}, "unknown front method 'bogus'"),
    "an unknown key": (None, 'tradeof = "seat_defl"\n', None, "did you mean 'tradeoff'"),
}


def _front_core(message: str) -> str:
    text = message.strip().removeprefix("qcar pareto: error: ")
    return re.sub(r"^(\S+\.toml: )?(\[pareto\]: )?", "", text)


@pytest.mark.parametrize("case", list(FRONT_BAD))
def test_every_front_end_checks_a_front_alike(case, tmp_path, monkeypatch, cli):
    from qcar.optimizer.study import load_study

    import qcar

    options, table, api_kw, needle = FRONT_BAD[case]
    monkeypatch.chdir(tmp_path)
    said = {}
    if options is not None:
        code, _, err = cli("pareto", "--tradeoff", "susp_defl", *options, "--quiet", "--out", "o")
        assert code == 2, err
        said["cli"] = err
    (tmp_path / "c.toml").write_text(SHORT + '[pareto]\ntradeoff = "susp_defl"\n' + table)
    code, _, err = cli("pareto", "--config", "c.toml", "--quiet", "--out", "o")
    assert code == 2, err
    said["config"] = err
    (tmp_path / "s.toml").write_text(PARETO_HEAD + '[pareto]\ntradeoff = "susp_defl"\n' + table)
    with pytest.raises(qcar.UsageError) as exc:
        load_study(tmp_path / "s.toml")
    said["study"] = str(exc.value)
    if api_kw is not None:
        with pytest.raises(qcar.UsageError) as exc:
            qcar.pareto("susp_defl", duration_s=0.5, lead_in_s=0.2, **api_kw)
        said["api"] = str(exc.value)
    assert not (tmp_path / "o").exists()
    for where, msg in said.items():
        assert len(msg.strip().splitlines()) == 1 and needle in msg, (where, msg)
    assert len({_front_core(m) for m in said.values()}) == 1, said


def test_the_pareto_keys_are_declared_once():
    from qcar.optimizer.pareto.settings import FRONT_KEYS, GRID_KEYS, FrontSpec

    assert _restating(r"PARETO_KEYS") == []
    assert set(FrontSpec.__dataclass_fields__) == {*FRONT_KEYS, "grid"}
    assert FrontSpec.from_mapping({"degree": 2}, study=True).grid == {"degree": 2}
    with pytest.raises(Exception, match="unknown key 'degree' in \\[pareto\\]"):
        FrontSpec.from_mapping({"degree": 2})
    assert GRID_KEYS == ("intervals_per_s", "degree")
