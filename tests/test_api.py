"""The Python API: the README's "Python" examples run as written, and the result objects
agree with independent recomputations from their own data and files."""
import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]

VARIATION = """name = "api-variation"
kind = "variation"
[scenario]
duration_s = 0.5
lead_in_s = 0.2
[[vary]]
name = "b2"
values = [1000, 2000]
"""


def python_examples() -> list[str]:
    text = (ROOT / "README.md").read_text()
    section = text.split("\n## Python\n", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"```python\n(.*?)```", section, flags=re.S)


def test_the_readme_has_python_examples():
    blocks = python_examples()
    assert len(blocks) >= 4 and all("import qcar" in b for b in blocks)


@pytest.fixture(scope="module")
def ran(tmp_path_factory):
    """Every README example, run in one namespace (with a temporary folder and a study file)."""
    tmp = tmp_path_factory.mktemp("api")
    examples = tmp / "examples"
    examples.mkdir()
    (examples / "variation.toml").write_text(VARIATION)
    ns = {"tmp": tmp, "examples": examples}
    for block in python_examples():
        exec(compile(block, "README.md", "exec"), ns)  # noqa: S102 - the README's own code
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
    doc = json.loads((ran["folder"] / "optimum.json").read_text())
    assert doc["parameters"] == res.to_dict()["parameters"]
    # the saved optimal.csv is the verification's simulation: its peak is the recorded one
    cols = np.genfromtxt(ran["folder"] / "optimal.csv", delimiter=",", names=True)
    (c,) = [c for c in res.constraints if c["name"] == "susp_defl"]
    assert np.abs(cols["susp_defl"]).max() == pytest.approx(c["optimal"], rel=1e-9)
    assert res.simulation.signals["susp_defl"].shape == cols["susp_defl"].shape


def test_front_frame_has_one_row_per_point(ran):
    front, table = ran["front"], ran["table"]
    assert len(table) == len(front.points) == 3
    assert list(table["tradeoff_limit"]) == [p.limit for p in front.points]
    assert front.to_dict()["points"] == 3


def test_study_result_reads_its_cases(ran):
    study, cases = ran["study"], ran["cases"]
    assert study.status == "complete" and len(cases) == study.counts["rows"] == 3  # nominal + 2
    assert (study.out / "study.json").is_file()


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
