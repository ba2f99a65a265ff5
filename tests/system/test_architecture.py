"""The package's shape: every module imports on its own, no import cycles, layers
that point one way, and no model named outside ``models/``."""
import ast
import io
import json
import re
import subprocess
import sys
import tokenize
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
#: Repository folder -> the import name it is installed as (pyproject.toml's package-dir).
FOLDERS = {"src/qcar": "qcar", "models": "qcar.models", "optimizer": "qcar.optimizer"}


def _modules() -> dict[str, Path]:
    """Every module of the package, by its dotted name."""
    out = {}
    for folder, pkg in FOLDERS.items():
        base = ROOT / folder
        for path in sorted(base.rglob("*.py")):
            rel = path.relative_to(base).with_suffix("")
            parts = [p for p in rel.parts if p != "__init__"]
            out[".".join([pkg, *parts])] = path
    return out


MODULES = _modules()


def _imports(name: str, path: Path) -> set[str]:
    """Project modules that ``name`` imports anywhere in its source (deferred imports included)."""
    is_pkg = path.name == "__init__.py"
    here = name if is_pkg else name.rpartition(".")[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = here.split(".")
                base = base[:len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            # "from pkg import submodule" imports the submodule, otherwise the module itself
            targets = [f"{mod}.{a.name}" if f"{mod}.{a.name}" in MODULES else mod for a in node.names]
        else:
            continue
        out.update(t for t in targets if t in MODULES and t != name)
    return out


GRAPH = {name: _imports(name, path) for name, path in MODULES.items()}


def test_the_module_list_covers_the_package():
    # guards the two tests below against silently checking nothing
    must = {"qcar", "qcar.models.vehicle", "qcar.optimizer.cli", "qcar.optimizer.study.cases"}
    assert must <= set(MODULES)
    assert "qcar.models.linear" in GRAPH["qcar.models.metrics"]


def test_every_module_imports_fresh_on_its_own():
    """Each module is imported with every qcar module forgotten first, so none relies on
    another having been imported before it (what an import cycle needs to work)."""
    names = sorted(n for n in MODULES if not n.endswith("__main__"))  # __main__ runs the CLI
    script = (
        "import importlib, json, sys\n"
        f"names = {names!r}\n"
        "bad = {}\n"
        "for n in names:\n"
        "    for m in [m for m in sys.modules if m == 'qcar' or m.startswith('qcar.')]:\n"
        "        del sys.modules[m]\n"
        "    try:\n"
        "        importlib.import_module(n)\n"
        "    except Exception as exc:\n"
        "        bad[n] = f'{type(exc).__name__}: {exc}'\n"
        "print(json.dumps(bad))\n"
    )
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=600,
                       cwd=ROOT / "tests")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout.strip().splitlines()[-1]) == {}


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_cycle_finder_finds_a_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_no_import_cycle():
    """Counting imports deferred into functions too: a cycle hidden that way is still one."""
    assert _cycles(GRAPH) == []


def test_models_never_import_the_optimizer():
    bad = {n: sorted(t for t in deps if t.startswith("qcar.optimizer"))
           for n, deps in GRAPH.items() if n.startswith("qcar.models")}
    assert {n: d for n, d in bad.items() if d} == {}


def _code_strings(path: Path) -> list[tuple[int, str]]:
    """String literals of a module that are not docstrings (help texts and messages included)."""
    src = path.read_text()
    docs = set()
    for node in ast.walk(ast.parse(src)):
        if isinstance(node, (ast.Module, ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                docs.add(body[0].value.lineno)
    return [(tok.start[0], tok.string) for tok in tokenize.generate_tokens(io.StringIO(src).readline)
            if tok.type == tokenize.STRING and tok.start[0] not in docs]


def test_no_model_named_outside_models():
    """The optimizer, the commands and the API learn models from :data:`qcar.models.vehicle.MODELS`:
    no code outside ``models/`` names one (documentation may)."""
    from qcar.models.vehicle import MODELS

    word = re.compile(r"\b(" + "|".join(map(re.escape, MODELS)) + r")\b")
    hits = []
    for name, path in MODULES.items():
        if name.startswith("qcar.models"):
            continue
        hits += [f"{path.relative_to(ROOT)}:{line}: {s}" for line, s in _code_strings(path) if word.search(s)]
    assert hits == []


@pytest.mark.parametrize("literal", ['("b1", "b2", "k1", "k2")', "TUNABLE"])
def test_tunable_parameters_are_declared_by_the_models_only(literal):
    pattern = re.compile(rf"(?<![\w.]){re.escape(literal)}(?!\w)")
    hits = [str(p.relative_to(ROOT)) for n, p in MODULES.items()
            if not n.startswith("qcar.models") and pattern.search(p.read_text())]
    assert hits == []


def test_models_declare_tunables_masses_and_constraints():
    from qcar.models.parameters import UNITS
    from qcar.models.vehicle import MODELS, OUTPUTS

    for m in MODELS.values():
        assert m.tunable and set(m.tunable) <= set(m.parameters)
        assert m.tunable_units == {n: UNITS[n] for n in m.tunable}
        assert set(m.constraints) <= set(OUTPUTS)
        # the static load is the declared masses times g, checked against the parameters themselves
        p = m.params()
        assert m.static_wheel_load(p) == pytest.approx(9.80665 * sum(p[k] for k in m.masses))
        # every mass parameter of the model is carried by the tyre
        assert set(m.masses) == {k for k in m.parameters if UNITS[k] == "kg"}


#: The layers, bottom up (README "Architecture"): a module may import its own layer and
#: the layers below, never one above. Each layer of the optimizer is a folder (two face
#: modules aside); the package roots hold the version only (and the old paths' aliases).
LAYERS = [
    ("roots", ["qcar", "qcar.optimizer"]),
    ("models", ["qcar.models"]),
    ("formulation", ["formulation"]),
    ("execution", ["execution"]),
    ("solvers", ["solvers"]),
    ("optimization", ["optimization"]),
    ("outputs", ["outputs"]),
    ("pareto", ["pareto"]),
    ("study, commands and the Python API", ["study", "commands", "api"]),
    ("command line", ["cli", "qcar.__main__"]),
]


def _layer(name: str) -> int:
    best, rank = -1, None
    for i, (_, members) in enumerate(LAYERS):
        for m in members:
            full = m if m.startswith("qcar") else f"qcar.optimizer.{m}"
            # a package root holds only itself: a new module must be placed in a layer
            inside = name.startswith(full + ".") and i > 0
            if (name == full or inside) and len(full) > best:
                best, rank = len(full), i
    assert rank is not None, f"{name} is in no layer: add it to LAYERS"
    return rank


def test_layers_point_one_way():
    bad = [f"{a} ({LAYERS[_layer(a)][0]}) imports {b} ({LAYERS[_layer(b)][0]})"
           for a, deps in sorted(GRAPH.items()) for b in sorted(deps) if _layer(b) > _layer(a)]
    assert bad == []


def test_layer_check_sees_an_upward_import():
    assert _layer("qcar.optimizer.outputs.writers") > _layer("qcar.optimizer.optimization.driver")
    assert _layer("qcar.optimizer.pareto.writers") > _layer("qcar.optimizer.outputs.writers")
    assert _layer("qcar.optimizer.solvers.collocation") > _layer("qcar.optimizer.execution.progress")


def test_every_optimizer_module_sits_in_its_layers_folder():
    """A newcomer places a module from its folder's name: only the face (``api``, ``cli``)
    sits loose in ``optimizer/``."""
    loose = [n for n, p in MODULES.items() if n.startswith("qcar.optimizer.") and n.count(".") == 2
             and p.name != "__init__.py" and n.rpartition(".")[2] not in ("api", "cli")]
    assert loose == []


def test_the_writers_read_the_result_types_not_the_driver():
    """The files of a result are written from its types (``optimization/result.py``), never
    from the driver or the load-case solver that made it."""
    assert "qcar.optimizer.optimization.result" in GRAPH["qcar.optimizer.outputs.writers"]
    solving = {"qcar.optimizer.optimization.driver", "qcar.optimizer.optimization.multicase"}
    assert GRAPH["qcar.optimizer.outputs.writers"] & solving == set()
    assert GRAPH["qcar.optimizer.optimization.result"] & solving == set()
