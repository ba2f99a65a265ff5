"""Docs that must hold: the studies README's examples load, CI runs the README's test command.

That every public module, class, function and method has a docstring is ruff's to check
(the ``D`` rules, numpy convention, in ``pyproject.toml``; ``ruff check .`` runs before pytest).
"""
import sys
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[2]


def test_ruff_checks_the_package_docstrings():
    """The docstring rules stay on for the package: D selected with the numpy convention, no
    presence rule (D100-D104, D106) ignored, and only tests and benchmarks exempt."""
    lint = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["ruff"]["lint"]
    assert "D" in lint["select"]
    assert lint["pydocstyle"]["convention"] == "numpy"
    assert not {"D", "D1", "D10", "D100", "D101", "D102", "D103", "D104", "D106"} & set(lint["ignore"])
    exempt = {pattern for pattern, rules in lint.get("per-file-ignores", {}).items()
              if any(r.startswith("D") for r in rules)}
    assert exempt <= {"tests/**", "benchmarks/**"}, exempt


def test_every_study_example_in_the_studies_readme_loads(tmp_path):
    """The commented examples of studies/README.md are valid study files, one per kind."""
    import re
    from pathlib import Path

    from qcar.optimizer.study import load_study

    text = (Path(__file__).resolve().parents[2] / "studies" / "README.md").read_text()
    blocks = re.findall(r"```toml\n(.*?)```", text, flags=re.S)
    kinds = set()
    for i, block in enumerate(blocks):
        f = tmp_path / f"example_{i}.toml"
        f.write_text(block)
        kinds.add(load_study(f).kind)
    assert kinds == {"variation", "grid", "sample", "optimize", "pareto"}


def test_ci_runs_the_readme_test_command_verbatim():
    """.ci/run's command is the README's quick-start test command, to the character (it lists the
    15 slowest tests)."""
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    readme = re.search(r"^(pip install \"\.\[test\]\" && .*?)\s+#", (root / "README.md").read_text(), re.M)
    ci = (root / ".ci" / "run").read_text().split("# --- the README's test command, verbatim ---\n")[1]
    assert readme is not None and ci.splitlines()[0] == readme.group(1)
    assert "--durations=15" in readme.group(1)
