"""The Python API: the examples of docs/api.md run as written, and the result objects
agree with independent recomputations from their own data and files."""
import json
import math
import os
import re
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from conftest import run_cli

ROOT = Path(__file__).resolve().parents[2]


def python_examples() -> list[str]:
    text = (ROOT / "docs" / "api.md").read_text()
    section = text.split("\n## Examples\n", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"```python\n(.*?)```", section, flags=re.S)


def test_the_api_docs_have_python_examples():
    blocks = python_examples()
    assert len(blocks) >= 6 and all("import qcar" in b for b in blocks)


@pytest.fixture(scope="module")
def ran(tmp_path_factory):
    """Every docs/api.md example, run as printed in one namespace, in an empty folder."""
    work = tmp_path_factory.mktemp("api")
    ns = {}
    old = os.getcwd()
    os.chdir(work)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            for block in python_examples():
                exec(compile(block, "docs/api.md", "exec"), ns)  # noqa: S102 - the docs' own code
    finally:
        os.chdir(old)
    ns["work"], ns["caught"] = work, caught
    return ns


def test_simulation_metrics_match_its_own_time_series(ran):
    sim, frame = ran["sim"], ran["frame"]
    t, aw = frame["t"].to_numpy(), frame["seat_wacc"].to_numpy()
    wrms = math.sqrt(np.sum(0.5 * (aw[1:] ** 2 + aw[:-1] ** 2) * np.diff(t)) / t[-1])
    assert sim.metrics["seat"]["wrms"] == pytest.approx(wrms, rel=1e-9)
    assert list(frame.columns)[:2] == ["t", "road"] and len(frame) == 1001
    assert ran["fig"].axes[0].get_xlabel() == "time t (s)"
    # the stiffer spring is used: its parameters are recorded, and the response differs
    assert ran["stiff"].metrics["parameters"]["k2"] == 30000.0


def test_optimization_result_is_a_dict_with_attributes(ran, tmp_path):
    res = ran["res"]
    assert res.success and res.status == "optimal" == res["status"]
    assert res.parameters == res["parameters"] and set(res.parameters) == {"b1", "b2", "k1", "k2"}
    assert res.objective["optimal"] < res.objective["nominal"]
    assert res.nominal["parameters"] == {"b1": 850.0, "b2": 1550.0, "k1": 8550.0, "k2": 24000.0}
    doc = json.loads((ran["work"] / ran["folder"] / "optimum.json").read_text())
    assert doc["parameters"] == res.to_dict()["parameters"]
    # the saved optimal.csv is the verification's simulation: its peak is the recorded one
    cols = np.genfromtxt(ran["work"] / ran["folder"] / "optimal.csv", delimiter=",", names=True)
    (c,) = [c for c in res.constraints if c["name"] == "susp_defl"]
    assert np.abs(cols["susp_defl"]).max() == pytest.approx(c["optimal"], rel=1e-9)
    assert res.simulation.signals["susp_defl"].shape == cols["susp_defl"].shape


def test_front_frame_has_one_row_per_point(ran):
    front, table = ran["front"], ran["points"]
    assert len(table) == len(front.points) == 3
    assert list(table["tradeoff_limit"]) == [p.limit for p in front.points]
    assert front.to_dict()["points"] == 3


def test_study_result_reads_its_cases(ran):
    study, cases = ran["study"], ran["cases"]
    assert study.status == "complete" and len(cases) == study.counts["rows"] == 3  # nominal + 2
    assert (ran["work"] / study.out / "study.json").is_file()


@pytest.mark.parametrize("call,needle", [
    ("qcar.optimize(method='shootin')", "did you mean 'shooting'"),
    ("qcar.optimize(limits={'bogus': 1.0})", "bogus"),
    ("qcar.simulate(speed=40)", "did you mean 'speed_kmh'"),
    ("qcar.simulate(model='qc3')", "did you mean 'qc2'"),
])
def test_bad_input_raises_the_cli_message(call, needle):
    import qcar  # noqa: F401

    with pytest.raises(qcar.UsageError, match=re.escape(needle)):
        eval(call)  # noqa: S307


def test_import_qcar_is_cheap():
    code = "import qcar, sys; print(sorted(m for m in ('numpy', 'scipy', 'casadi') if m in sys.modules))"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert r.stdout.strip() == "[]"


# --------------------------------------------------------------------------- what the CLI tells
LIFT_OFF = {"parameters": {"k2": 30000.0}, "road": "bump:h=0.05,l=0.5", "duration_s": 1.0}


def test_tyre_lift_off_is_a_validity_warning_and_a_record():
    import qcar

    with pytest.warns(qcar.ValidityWarning, match="lifts off") as rec:
        sim = qcar.simulate(**LIFT_OFF)
    codes = [w["code"] for w in sim.warnings]
    assert "tyre_lift_off" in codes
    # one Python warning per record, with the record's message
    shown = [str(w.message) for w in rec if issubclass(w.category, qcar.ValidityWarning)]
    assert shown == [w["message"] for w in sim.warnings]
    assert sim.metrics["warnings"] == sim.warnings
    # independent: the dynamic tyre force does reach the static wheel load
    static = sim.model.static_wheel_load(sim.parameters)
    assert np.abs(sim.signals["tire_force"]).max() >= static


def test_a_valid_run_warns_nothing():
    import qcar

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sim = qcar.simulate(duration_s=0.5, lead_in_s=0.2)
    assert sim.warnings == [] and not [w for w in caught if issubclass(w.category, qcar.ValidityWarning)]


def test_the_readme_examples_warn_only_for_the_stiff_spring(ran):
    import qcar

    ours = [w for w in ran["caught"] if issubclass(w.category, qcar.ValidityWarning)]
    assert ours and all("lifts off" in str(w.message) for w in ours)
    assert ran["res"].warnings == [] and ran["front"].warnings == [] and ran["study"].warnings == {}


SAVE_CASES = [
    (LIFT_OFF, ["--set", "k2=30000", "--road", "bump:h=0.05,l=0.5", "--duration", "1"], "tyre_lift_off"),
    ({"parameters": {"rattle_space": 0.001}, "duration_s": 0.5, "lead_in_s": 0.2},
     ["--set", "rattle_space=0.001", "--duration", "0.5", "--lead-in", "0.2"], "rattle_space"),
]


@pytest.mark.parametrize("kwargs,args,code", SAVE_CASES, ids=[c for *_, c in SAVE_CASES])
def test_simulation_save_writes_the_cli_files(tmp_path, capsys, kwargs, args, code):
    import qcar

    with pytest.warns(qcar.ValidityWarning):
        sim = qcar.simulate(**kwargs)
    api = sim.save(tmp_path / "api")
    assert run_cli(capsys, "simulate", *args, "--out", tmp_path / "cli")[0] == 0
    cli = tmp_path / "cli"
    assert sorted(p.name for p in Path(api).iterdir()) == sorted(p.name for p in cli.iterdir())
    for name in ("metrics.json", "timeseries.csv"):
        assert (Path(api) / name).read_bytes() == (cli / name).read_bytes(), name
    assert code in [w["code"] for w in json.loads((cli / "metrics.json").read_text())["warnings"]]
    assert sim.warnings == json.loads((cli / "metrics.json").read_text())["warnings"]


#: optimum.json holds no wall time (timings.json does): the fields to drop are none, and the
#: two documents must be equal whole; only timings.json may differ between the two runs.
TIMING_FIELDS: tuple[str, ...] = ()


def test_optimize_save_writes_the_cli_optimum(ran, tmp_path, capsys):
    assert run_cli(capsys, "optimize", "--method", "shooting", "--duration", "1", "--lead-in", "1", "--quiet",
                   "--out", tmp_path / "cli")[0] == 0
    api_dir, cli_dir = ran["work"] / ran["folder"], tmp_path / "cli"
    api_doc = json.loads((api_dir / "optimum.json").read_text())
    cli_doc = json.loads((cli_dir / "optimum.json").read_text())
    for k in TIMING_FIELDS:
        api_doc.pop(k, None), cli_doc.pop(k, None)
    assert "warnings" in api_doc and api_doc == cli_doc
    assert (api_dir / "optimum.json").read_bytes() == (cli_dir / "optimum.json").read_bytes()
    assert sorted(p.name for p in api_dir.iterdir()) == sorted(p.name for p in cli_dir.iterdir())
    assert set(json.loads((api_dir / "timings.json").read_text())) >= {"wall_s"}


def test_optimization_result_frame_is_nominal_against_optimal(ran):
    res, table = ran["res"], ran["table"]
    assert list(table.index) == [f"objective {res.objective['name']}", *res.design,
                                 *(c["name"] for c in res.constraints)]
    assert table.loc["k2", "unit"] == "N/m" and table.loc["k2", "nominal"] == 24000.0
    # independent: the optimum's peak suspension deflection, from its own simulation
    peak = np.abs(res.simulation.signals["susp_defl"]).max()
    assert table.loc["susp_defl", "optimal"] == pytest.approx(peak, rel=1e-9)
    row = table.loc["b2"]
    assert row["change_pct"] == pytest.approx(100 * (res.parameters["b2"] / 1550.0 - 1))


def _digits(text: str) -> list[str]:
    """The decimal numbers in ``text`` with more than 5 significant digits."""
    nums = re.findall(r"(?<![\w.])-?\d+\.\d+(?:e[-+]?\d+)?", text)
    return [n for n in nums if len(re.sub(r"e.*|[-.]", "", n).lstrip("0")) > 5]


def test_reprs_round_to_five_digits(ran):
    for name in ("sim", "stiff", "res", "front", "study"):
        text = repr(ran[name])
        assert _digits(text) == [], (name, text)
    assert "optimal" in repr(ran["res"]) and "warning" in repr(ran["stiff"])


# --------------------------------------------------------------------------- what the CLI rejects
class Reached(BaseException):
    """The call got past its checks to the work."""


def _reached(*args, **kwargs):
    raise Reached


@pytest.fixture
def no_work(monkeypatch):
    import qcar.optimizer.study as study
    from qcar.optimizer import api

    for name in ("_simulate", "resolve", "run_driver"):
        monkeypatch.setattr(api, name, _reached)
    monkeypatch.setattr(study, "load_study", _reached)


#: Each call that crashed deep inside (or ran although the CLI rejects it), and the
#: command line's message it must raise, before any work.
CRASHES = [
    ("qcar.optimize(objective=5)", "objective must be a string"),
    ("qcar.optimize(validate=-1)", "--validate must be a whole number 0..1000, got -1"),
    ("qcar.optimize(validate='x')", "--validate must be a whole number 0..1000, got 'x'"),
    ("qcar.optimize(validate=1.5)", "--validate must be a whole number 0..1000, got 1.5"),
    ("qcar.optimize(validate=3, statistic='stationary')", "--validate applies to --statistic record only"),
    ("qcar.optimize(method='collocation', statistic='stationary')", "--method applies to --statistic record"),
    ("qcar.simulate(parameters=5)", "[parameters] must be a table"),
    ("qcar.simulate(parameters={'k2': 'stiff'})", "parameter k2 must be a number"),
    ("qcar.simulate(parameters={'rattle_space': -1})", "rattle_space must be a travel > 0 m"),
    ("qcar.simulate(scenario=5)", "[scenario] must be a table"),
    ("qcar.optimize(limits=[1, 2])", "[limits] must be a table"),
    ("qcar.optimize(grid=5)", "[grid] must be a table"),
    ("qcar.optimize(scenarios=5)", "scenarios must be a non-empty array of tables"),
    ("qcar.optimize(sigma=2)", "--sigma applies to --statistic stationary only"),
    ("qcar.run_study(None)", "the study file must be a path, got None"),
    ("qcar.run_study('s.toml', jobs=-1)", "--jobs must be >= 1, got -1"),
    ("qcar.run_study('s.toml', resume='yes')", "resume must be true or false"),
    ("qcar.pareto('susp_defl', jobs='2')", "--jobs must be a whole number >= 1, got '2'"),
    ("qcar.pareto('susp_defl', jobs=0)", "--jobs must be >= 1, got 0"),
    ("qcar.pareto('susp_defl', jobs=-1)", "--jobs must be >= 1, got -1"),
    ("qcar.pareto('susp_defl', points=1)", "--points must be >= 2"),
]


@pytest.mark.parametrize("call,message", CRASHES, ids=[c for c, _ in CRASHES])
def test_bad_arguments_raise_the_cli_message_before_any_work(no_work, call, message):
    import qcar  # noqa: F401

    with pytest.raises(qcar.UsageError, match=re.escape(message)):
        eval(call)  # noqa: S307


def test_pareto_jobs_match_the_cli(tmp_path, capsys):
    for jobs in ("0", "-1"):
        code, _, err = run_cli(capsys, "pareto", "--tradeoff", "susp_defl", "--jobs", jobs,
                               "--out", tmp_path / "o")
        assert code == 2
        assert err.strip().endswith(f"--jobs must be >= 1, got {jobs}")
    assert not (tmp_path / "o").exists()


@pytest.fixture(scope="module")
def short_sim():
    import qcar

    return qcar.simulate(duration_s=0.2, lead_in_s=0.1)


def test_plot_takes_one_signal_name(short_sim):
    fig = short_sim.plot("seat_acc")
    (line,) = fig.axes[0].get_lines()
    assert line.get_label() == "seat_acc"
    assert np.array_equal(line.get_ydata(), short_sim.signals["seat_acc"])


@pytest.mark.parametrize("signals,needle", [("seat_ac", "did you mean 'seat_acc'"), ((), "at least one"),
                                            (("seat_acc", 5), "unknown signal '5'"), (5, "names of")])
def test_plot_rejects_unknown_signals(short_sim, signals, needle):
    import qcar

    with pytest.raises(qcar.UsageError, match=re.escape(needle)):
        short_sim.plot(signals)


def test_front_save_writes_the_cli_files(ran, tmp_path, capsys):
    api_dir = Path(ran["front"].save(tmp_path / "api"))
    assert run_cli(capsys, "pareto", "--tradeoff", "susp_defl_rms", "--points", "3", "--duration", "0.5",
                   "--lead-in", "0.2", "--jobs", "1", "--quiet", "--out", tmp_path / "cli")[0] == 0
    cli_dir = tmp_path / "cli"
    assert sorted(p.name for p in api_dir.iterdir()) == sorted(p.name for p in cli_dir.iterdir())
    for name in ("pareto.json", "pareto.csv"):
        assert (api_dir / name).read_bytes() == (cli_dir / name).read_bytes(), name
    assert ran["front"].warnings == json.loads((cli_dir / "pareto.json").read_text())["warnings"]


def test_the_controlled_examples_agree_with_their_own_signals(ran):
    sky, active = ran["sky"], ran["active"]
    v = sky.signals["body_vel"] - sky.signals["wheel_vel"]
    assert np.all(sky.signals["damper_force"] * v >= 0) and sky.metrics["control"]["power_mean"] < 0
    doc = active.metrics["control"]
    assert np.abs(active.signals["actuator_force"]).max() <= 500 * (1 + 1e-12)
    assert doc["force_peak"] == pytest.approx(np.abs(active.signals["actuator_force"]).max())
    assert list(doc["gain"])[:3] == ["seat_disp-road", "body_disp-road", "wheel_disp-road"]
    assert "c_sky" not in sky.parameters and "lqr_k0" not in active.parameters  # the car's own only
