"""Input rules that the command line, ``--config`` files, study files and ``design.toml``
share: numbers are numbers (never quoted, never booleans), TOML inputs are regular files
nested at most 100 levels, option values are never empty, and ``--starts`` is capped.

Every rejection is exit 2 with one line on stderr naming the key, no traceback, nothing
written, and it happens before any simulation or solve: :func:`no_work` makes those raise.
"""
import os
import threading

import pytest
from qcar.optimizer.errors import UsageError


class Reached(BaseException):
    """A simulation or a solve was started (an input error was found too late)."""


@pytest.fixture
def no_work(monkeypatch):
    """Every simulation, solve and study case raises :class:`Reached`."""
    import importlib

    import qcar.optimizer.driver as driver
    import qcar.optimizer.pareto.methods as front_methods
    import qcar.optimizer.problem as problem
    import qcar.optimizer.study.pareto as pareto_study
    from qcar.optimizer.study import run as run_mod

    sim_mod = importlib.import_module("qcar.models.linear")  # the package names a function so

    def reached(*a, **k):
        raise Reached

    for mod, name in ((sim_mod, "simulate"), (problem, "simulate"), (driver, "optimize"),
                      (front_methods, "compute_front"), (pareto_study, "compute_front"),
                      (run_mod, "_run_cases_into")):
        monkeypatch.setattr(mod, name, reached)


def rejected(cli, tmp_path, *args, needles=()):
    """Run ``qcar *args``; assert exit 2, one stderr line holding ``needles``, nothing new in
    ``tmp_path``; return that line."""
    before = sorted(p.name for p in tmp_path.iterdir())
    code, out, err = cli(*args)
    lines = err.strip().splitlines()
    assert code == 2, (code, err)
    assert len(lines) == 1 and "Traceback" not in err, err
    for n in needles:
        assert n in lines[0], (n, lines[0])
    assert sorted(p.name for p in tmp_path.iterdir()) == before
    return lines[0]


STUDY_HEAD = 'kind = "optimize"\n[scenario]\nduration_s = 0.5\nlead_in_s = 0.2\n'


def optimize_table(text: str) -> str:
    """A config's text as a study's ``[optimize]`` table (``[x]`` -> ``[optimize.x]``)."""
    lines = text.splitlines()
    i = next((j for j, ln in enumerate(lines) if ln.startswith("[")), len(lines))
    tables = [f"[[optimize.{ln[2:]}" if ln.startswith("[[") else f"[optimize.{ln[1:]}" if ln.startswith("[")
              else ln for ln in lines[i:]]
    return STUDY_HEAD + "[optimize]\n" + "\n".join(lines[:i] + tables) + "\n"


# ------------------------------------------------------------------ numbers are numbers
#: (config text, words the message must hold). Each goes to --config and to a study's [optimize].
NOT_NUMBERS = [
    ('statistic = "stationary"\nsigma = true\n', ["sigma", "boolean true"]),
    ('statistic = "stationary"\nsigma = "3"\n', ["sigma", "string '3'"]),
    ('[limits]\nsusp_defl = "0.02"\n', ["susp_defl", "string '0.02'"]),
    ("[limits]\nsusp_defl = true\n", ["susp_defl", "boolean true"]),
    ('[bounds]\nb2 = ["400", "900"]\n', ["b2", "string '400'"]),
    ("[bounds]\nb2 = [400, false]\n", ["b2", "boolean false"]),
    ('[bounds]\nb2 = "400:900"\n', ["b2", "pair"]),
    ('[[scenarios]]\nroad = "iso8608:C"\n[scenarios.parameters]\nmp = "80"\n', ["mp", "string '80'"]),
    ('[[scenarios]]\nroad = "iso8608:C"\n[scenarios.limits]\nsusp_defl = "0.02"\n',
     ["susp_defl", "string '0.02'"]),
]


@pytest.mark.parametrize("text,needles", NOT_NUMBERS)
def test_a_quoted_number_or_a_boolean_is_refused_by_config_and_study(cli, tmp_path, no_work, text,
                                                                         needles):
    cfg = tmp_path / "c.toml"
    cfg.write_text(text)
    line = rejected(cli, tmp_path, "optimize", "--config", cfg, "--out", tmp_path / "o", needles=needles)
    study = tmp_path / "s.toml"
    study.write_text(optimize_table(text))
    line2 = rejected(cli, tmp_path, "study", study, "--out", tmp_path / "o", needles=needles)
    assert "s.toml" in line2
    # the same rule, the same words
    assert line.split("error: ", 1)[1] in line2, (line, line2)


@pytest.mark.parametrize("text,needles", [
    ('[parameters]\nkt = "200000"\n', ["kt", "string '200000'"]),
    ("[parameters]\nk2 = true\n", ["k2", "boolean true"]),
    ('[grid]\nintervals_per_s = "100"\n', ["grid", "string '100'"]),
    ('[pareto]\nrange = ["0.01", "0.02"]\n', ["range"]),
])
def test_config_only_tables_refuse_quoted_numbers(cli, tmp_path, no_work, text, needles):
    cfg = tmp_path / "c.toml"
    cfg.write_text(text)
    cmd = ["pareto", "--tradeoff", "susp_defl"] if "[pareto]" in text else ["optimize"]
    rejected(cli, tmp_path, *cmd, "--config", cfg, "--out", tmp_path / "o", needles=needles)


@pytest.mark.parametrize("text,needles", [
    ('kind = "grid"\n[parameters]\nkt = "200000"\n[[vary]]\nname = "b2"\nvalues = [1000]\n',
     ["kt", "string '200000'"]),
    ('kind = "grid"\n[[vary]]\nname = "b2"\nvalues = ["400", "900"]\n', ["b2", "string '400'"]),
    ('kind = "grid"\n[[vary]]\nname = "b2"\nvalues = [true]\n', ["b2", "boolean true"]),
    ('kind = "pareto"\n[pareto]\ntradeoff = "susp_defl"\nrange = ["0.01", "0.02"]\n', ["range", "'0.01'"]),
])
def test_study_tables_refuse_quoted_numbers(cli, tmp_path, no_work, text, needles):
    study = tmp_path / "s.toml"
    study.write_text(text)
    rejected(cli, tmp_path, "study", study, "--out", tmp_path / "o", needles=needles)


def test_the_python_api_refuses_quoted_numbers():
    from qcar.optimizer.spec import ProblemSpec

    for spec, word in ((ProblemSpec(limits={"susp_defl": "0.02"}), "susp_defl"),
                       (ProblemSpec(bounds={"b2": ("400", "900")}), "b2"),
                       (ProblemSpec(parameters={"kt": "2e5"}), "kt"),
                       (ProblemSpec(statistic="stationary", method="lyapunov", sigma=True), "sigma")):
        with pytest.raises(UsageError, match=word):
            spec.validate()


@pytest.mark.parametrize("value,needles", [('"1000.0"', ["b2", "string '1000.0'"]),
                                           ("true", ["b2", "boolean true"]), ("nan", ["b2", "finite"])])
def test_a_design_file_refuses_what_is_no_finite_number(cli, tmp_path, no_work, value, needles):
    d = tmp_path / "design.toml"
    d.write_text(f"[parameters]\nb2 = {value}\n")
    rejected(cli, tmp_path, "simulate", "--design", d, "--out", tmp_path / "o", needles=needles)
    rejected(cli, tmp_path, "optimize", "--start", d, "--out", tmp_path / "o", needles=needles)


def test_the_command_line_still_reads_its_text_as_numbers():
    from qcar.optimizer.options import parse_float, parse_float_pair

    assert parse_float("0.02", "--limit susp_defl") == 0.02
    assert parse_float_pair("400:900", "--bounds b2") == (400.0, 900.0)
    for bad, word in (("abc", "must be a number"), ("nan", "finite"), ("inf", "finite")):
        with pytest.raises(UsageError, match=word):
            parse_float(bad, "--sigma")
    with pytest.raises(UsageError, match="LO:HI"):
        parse_float_pair("400", "--bounds b2")


# ------------------------------------------------------------------ load cases: design variables
LOAD_CASES = ('[[scenarios]]\nroad = "iso8608:C"\n'
              '[[scenarios]]\nroad = "iso8608:D"\n[scenarios.parameters]\nb2 = 1000.0\n')


def test_a_design_variable_in_a_load_case_is_refused_before_any_simulation(cli, tmp_path, no_work):
    # the second case holds it: the first case's nominal design is not simulated first
    needles = ["scenario 2", "parameters.b2 is a design variable"]
    cfg = tmp_path / "c.toml"
    cfg.write_text(LOAD_CASES)
    line = rejected(cli, tmp_path, "optimize", "--config", cfg, "--out", tmp_path / "o", needles=needles)
    study = tmp_path / "s.toml"
    study.write_text(optimize_table(LOAD_CASES))
    line2 = rejected(cli, tmp_path, "study", study, "--out", tmp_path / "o", needles=needles)
    assert line.split("error: ", 1)[1] in line2


def test_the_python_api_refuses_a_design_variable_in_a_load_case(no_work):
    from qcar.optimizer.spec import ProblemSpec

    spec = ProblemSpec(design=("b2", "k2"), scenarios=[{"road": "iso8608:C"},
                                                      {"parameters": {"k2": 20000.0}}])
    with pytest.raises(UsageError, match="scenario 2 .*parameters.k2 is a design variable"):
        spec.validate()
    ProblemSpec(design=("b2",), scenarios=[{"parameters": {"k2": 20000.0}}]).validate()  # not tuned


def test_a_load_case_may_set_a_parameter_that_is_not_tuned(cli, tmp_path, no_work):
    cfg = tmp_path / "c.toml"
    cfg.write_text(LOAD_CASES)
    with pytest.raises(Reached):  # b2 is not a design variable here: the problem is valid
        cli("optimize", "--config", cfg, "--design", "b1,k2", "--out", tmp_path / "o")


# ------------------------------------------------------------------ TOML files
DEEP = {
    "arrays": "x = " + "[" * 5000 + "]" * 5000 + "\n",
    "inline tables": "x = " + "{a = " * 5000 + "1" + "}" * 5000 + "\n",
    "dotted keys": "x" + ".a" * 5000 + " = 1\n",
    "table headers": "[" + "a." * 5000 + "a]\nx = 1\n",
}
TOML_COMMANDS = {
    "config": lambda f, out: ["optimize", "--config", f, "--out", out],
    "pareto config": lambda f, out: ["pareto", "--tradeoff", "susp_defl", "--config", f, "--out", out],
    "study": lambda f, out: ["study", f, "--out", out],
    "design": lambda f, out: ["simulate", "--design", f, "--out", out],
    "start": lambda f, out: ["optimize", "--start", f, "--out", out],
    "model": lambda f, out: ["model", "--design", f],
}


@pytest.mark.parametrize("command", sorted(TOML_COMMANDS))
@pytest.mark.parametrize("form", sorted(DEEP))
def test_a_deeply_nested_toml_file_is_exit_2(cli, tmp_path, no_work, command, form):
    f = tmp_path / "deep.toml"
    f.write_text(DEEP[form])
    rejected(cli, tmp_path, *TOML_COMMANDS[command](f, tmp_path / "o"),
             needles=["deep.toml", "nested deeper than 100 levels"])


def test_nesting_counts_levels_and_stops_at_100(tmp_path):
    from qcar.optimizer.spec import MAX_DEPTH, nesting_depth, read_toml

    assert MAX_DEPTH == 100
    assert nesting_depth(1) == 0 and nesting_depth({}) == 1 and nesting_depth({"a": [1, {"b": []}]}) == 4
    f = tmp_path / "n.toml"
    f.write_text("x = " + "[" * 99 + "]" * 99 + "\n")  # the document and 99 arrays: 100 levels
    assert nesting_depth(read_toml(f)) == 100
    f.write_text("x = " + "[" * 100 + "]" * 100 + "\n")
    with pytest.raises(UsageError, match="nested deeper than 100"):
        read_toml(f)


def _in_thread(fn):
    """Run ``fn`` in a thread; ``(finished, result)``. A read of a FIFO would block it for
    good, so a generous join limit is only the test's way of not hanging itself."""
    box = {}
    t = threading.Thread(target=lambda: box.setdefault("r", fn()), daemon=True)
    t.start()
    t.join(120)
    return not t.is_alive(), box.get("r")


@pytest.mark.parametrize("command", sorted(TOML_COMMANDS))
def test_a_fifo_as_a_toml_file_is_exit_2_without_reading_it(cli, tmp_path, no_work, command):
    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    finished, res = _in_thread(lambda: cli(*TOML_COMMANDS[command](fifo, tmp_path / "o")))
    if not finished:  # release the blocked reader before failing
        with open(fifo, "w"):
            pass
    assert finished, "qcar opened the FIFO and blocked on it"
    code, _, err = res
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert "pipe.toml" in err and "FIFO" in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pipe.toml"]


@pytest.mark.parametrize("command", sorted(TOML_COMMANDS))
def test_a_directory_or_a_huge_file_as_a_toml_file_is_exit_2(cli, tmp_path, no_work, command):
    d = tmp_path / "dir.toml"
    d.mkdir()
    rejected(cli, tmp_path, *TOML_COMMANDS[command](d, tmp_path / "o"), needles=["dir.toml", "directory"])
    from qcar.optimizer.spec import MAX_TOML_BYTES

    big = tmp_path / "big.toml"
    with open(big, "wb") as f:  # sparse: nothing is written to disk, nothing read
        f.truncate(MAX_TOML_BYTES + 1)
    rejected(cli, tmp_path, *TOML_COMMANDS[command](big, tmp_path / "o"),
             needles=["big.toml", f"at most {MAX_TOML_BYTES:,} bytes"])


# ------------------------------------------------------------------ empty option values
EMPTY = [
    ("simulate", "--design"), ("simulate", "--out"), ("simulate", "--set"), ("simulate", "--road"),
    ("optimize", "--config"), ("optimize", "--start"), ("optimize", "--out"), ("optimize", "--limit"),
    ("optimize", "--bounds"), ("optimize", "--design"), ("optimize", "--objective"), ("optimize", "--sigma"),
    ("pareto", "--tradeoff"), ("pareto", "--range"), ("pareto", "--config"),
    ("study", "--scheduler"), ("study", "--out"), ("model", "--design"), ("comfort", "--column"),
]


@pytest.mark.parametrize("value", ["", "  "])
@pytest.mark.parametrize("command,option", EMPTY)
def test_an_empty_option_value_is_exit_2(cli, tmp_path, no_work, command, option, value):
    study = tmp_path / "s.toml"
    study.write_text('kind = "grid"\n[[vary]]\nname = "b2"\nvalues = [1000]\n')
    rec = tmp_path / "r.csv"
    rec.write_text("t,a\n0,0\n0.001,0\n")
    head = {"study": [study], "comfort": [rec], "pareto": ["--tradeoff", "susp_defl"]}.get(command, [])
    out = [] if option == "--out" or command in ("model", "comfort") else ["--out", tmp_path / "o"]
    for form in ([option, value], [f"{option}={value}"]):
        rejected(cli, tmp_path, command, *head, *form, *out,
                 needles=[f"argument {option}", "empty"])


@pytest.mark.parametrize("argv", [["study", ""], ["comfort", " "]])
def test_an_empty_file_argument_is_exit_2(cli, tmp_path, no_work, argv):
    rejected(cli, tmp_path, *argv, needles=["FILE", "empty"])


# ------------------------------------------------------------------ --starts
@pytest.mark.parametrize("command", [["optimize"], ["pareto", "--tradeoff", "susp_defl"]])
def test_starts_is_capped_before_any_work(cli, tmp_path, no_work, command):
    rejected(cli, tmp_path, *command, "--starts", "100000000000", "--out", tmp_path / "o",
             needles=["--starts", "<= 1,000"])
    rejected(cli, tmp_path, *command, "--starts", "1001", "--out", tmp_path / "o", needles=["--starts"])
    with pytest.raises(Reached):  # the cap itself is allowed
        cli(*command, "--starts", "1000", "--duration", "0.5", "--lead-in", "0.2", "--out", tmp_path / "o")


@pytest.mark.parametrize("speed", ['"30"', "true"])
def test_a_load_case_speed_that_is_no_number_is_exit_2_naming_the_key(tmp_path, capsys, speed):
    """Found by the fuzz in CI: a quoted speed in a load case crashed the label of the
    message (``{speed:g}``) instead of naming the key."""
    from qcar.optimizer.cli import main

    cfg = tmp_path / "c.toml"
    cfg.write_text(f'[[scenarios]]\nroad = "iso8608:C"\nspeed_kmh = {speed}\n')
    out = tmp_path / "o"
    assert main(["optimize", "--config", str(cfg), "--duration", "0.5", "--lead-in", "0.2",
                 "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "speed_kmh" in err and "internal error" not in err, err
    assert not out.exists()
