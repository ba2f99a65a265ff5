"""Every public module, function, class and method of the packages has a docstring."""
import importlib
import inspect
import pkgutil

import pytest

PACKAGES = ("qcar", "qcar.models", "qcar.optimizer")


def modules():
    out = []
    for pkg_name in PACKAGES:
        pkg = importlib.import_module(pkg_name)
        out.append(pkg_name)
        if pkg_name == "qcar":
            continue  # its subpackages live in other folders (package-dir) and are walked on their own
        for info in pkgutil.walk_packages(pkg.__path__, prefix=f"{pkg_name}."):
            if not any(part.startswith("_") for part in info.name.split(".")):
                out.append(info.name)
    return sorted(out)


def undocumented(mod):
    missing = []
    if not (mod.__doc__ or "").strip():
        missing.append(mod.__name__)
    for name, obj in vars(mod).items():
        if name.startswith("_") or getattr(obj, "__module__", None) != mod.__name__:
            continue
        if not (inspect.isfunction(obj) or inspect.isclass(obj)):
            continue
        if not (inspect.getdoc(obj) or "").strip():
            missing.append(f"{mod.__name__}.{name}")
        if inspect.isclass(obj):
            for attr, member in vars(obj).items():
                if attr.startswith("_"):
                    continue
                if isinstance(member, (staticmethod, classmethod)):
                    member = member.__func__
                if not (inspect.isfunction(member) or isinstance(member, property)):
                    continue
                # an override may inherit the documented base method's docstring
                if not (inspect.getdoc(getattr(obj, attr, member)) or "").strip():
                    missing.append(f"{mod.__name__}.{name}.{attr}")
    return missing


def test_the_walk_finds_the_modules():
    found = modules()
    for name in ("qcar.models.weighting", "qcar.models.linear", "qcar.optimizer.cli",
                 "qcar.optimizer.commands.simulate"):
        assert name in found


@pytest.mark.parametrize("module", modules())
def test_public_api_has_docstrings(module):
    assert undocumented(importlib.import_module(module)) == []


def test_every_study_example_in_the_studies_readme_loads(tmp_path):
    """The commented examples of studies/README.md are valid study files, one per kind."""
    import re
    from pathlib import Path

    from qcar.optimizer.study import load_study

    text = (Path(__file__).resolve().parents[1] / "studies" / "README.md").read_text()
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

    root = Path(__file__).resolve().parents[1]
    readme = re.search(r"^(pip install \"\.\[test\]\" && .*?)\s+#", (root / "README.md").read_text(), re.M)
    ci = (root / ".ci" / "run").read_text().split("# --- the README's test command, verbatim ---\n")[1]
    assert readme is not None and ci.splitlines()[0] == readme.group(1)
    assert "--durations=15" in readme.group(1)
