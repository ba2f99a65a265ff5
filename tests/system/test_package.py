"""The distribution installs one import package, ``qcar``, and never imports a
top-level ``models`` or ``optimizer`` that happens to be on the path."""
import math
import re
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _build_wheel(dest: Path) -> Path:
    # an isolated build, as `pip install .` does: the result does not depend on the venv's setuptools
    cmd = [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(dest), str(ROOT)]
    subprocess.run(cmd, check=True, capture_output=True, text=True, timeout=300)
    (wheel,) = dest.glob("qcar-*.whl")
    return wheel


def test_wheel_has_one_top_level_package(tmp_path):
    wheel = _build_wheel(tmp_path)
    with zipfile.ZipFile(wheel) as zf:
        names = zf.namelist()
        (top_level,) = [n for n in names if n.endswith(".dist-info/top_level.txt")] or [None]
        tops = {n.split("/")[0] for n in names if not n.split("/")[0].endswith((".dist-info", ".data"))}
        assert tops == {"qcar"}, tops
        if top_level is not None:
            assert zf.read(top_level).decode().split() == ["qcar"]
        # the physics and the optimizer are inside it
        assert "qcar/models/vehicle.py" in names and "qcar/optimizer/cli.py" in names


def test_cli_ignores_a_foreign_models_package(tmp_path):
    for pkg in ("models", "optimizer"):
        (tmp_path / pkg).mkdir()
        (tmp_path / pkg / "__init__.py").write_text("raise ImportError('foreign package imported')\n")
    out = tmp_path / "run"
    r = subprocess.run([sys.executable, "-m", "qcar", "simulate", "--duration", "0.5", "--out", str(out)],
                       cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert (out / "metrics.json").is_file()
    assert "foreign" not in r.stderr


def test_every_input_error_is_an_exported_usage_error():
    """One class for bad input: the models' own errors are qcar.UsageError subclasses, exported
    from qcar, and the optimizer's UsageError is the same class (every ``except`` still works)."""
    from qcar.models import errors as model_errors
    from qcar.optimizer import errors as optimizer_errors

    import qcar

    assert qcar.UsageError is optimizer_errors.UsageError is model_errors.UsageError
    for name in ("ParameterError", "RoadError", "ScenarioError"):
        cls = getattr(qcar, name)
        assert name in qcar.__all__ and cls is getattr(model_errors, name)
        assert issubclass(cls, qcar.UsageError) and issubclass(cls, ValueError)
    assert set(optimizer_errors.INPUT_ERRORS) == {qcar.UsageError}
    assert issubclass(qcar.ValidityWarning, UserWarning) and "ValidityWarning" in qcar.__all__


#: Bad values the models reject themselves (parameters, scenario fields, roads): each is a
#: qcar.UsageError with the command line's message.
MODEL_BAD = [
    ({"parameters": {"k2": -1.0}}, "parameter k2 must be >= 0"),
    ({"parameters": {"ms": 0.0}}, "parameter ms must be > 0"),
    ({"parameters": {"mu": -5.0}}, "parameter mu"),
    ({"parameters": {"kt": math.inf}}, "parameter kt must be finite"),
    ({"parameters": {"b2": math.nan}}, "parameter b2 must be finite"),
    ({"parameters": {"k22": 1.0}}, "k22"),
    ({"speed_kmh": -1.0}, "speed_kmh"),
    ({"speed_kmh": 0.0}, "speed_kmh"),
    ({"duration_s": 0.0}, "duration_s"),
    ({"duration_s": -2.0}, "duration_s"),
    ({"dt": 0.0}, "dt"),
    ({"dt": 0.5}, "too coarse"),
    ({"lead_in_s": -1.0}, "lead_in_s"),
    ({"seed": -1}, "seed"),
    ({"seed": 1.5}, "seed"),
    ({"duration_s": 1e9}, "samples"),
    ({"road": "bogus"}, "unknown road kind 'bogus'"),
    ({"road": "iso8608:Q"}, "Q"),
    ({"road": "iso8608"}, "ISO 8608 class"),
    ({"road": "bump:h=x"}, "bump"),
    ({"road": "sine:wl=-1"}, "wl must be > 0"),
    ({"road": "csv:/nonexistent/road.csv"}, "road.csv"),
]


@pytest.mark.parametrize("kwargs,needle", MODEL_BAD, ids=[repr(k) for k, _ in MODEL_BAD])
def test_model_input_errors_are_usage_errors(kwargs, needle):
    import qcar

    with pytest.raises(qcar.UsageError, match=re.escape(needle)):
        qcar.simulate(**kwargs)
