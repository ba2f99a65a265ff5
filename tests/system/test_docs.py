"""Docs that must hold: the studies README's examples load, CI runs the README's test command.

That every public module, class, function and method has a docstring is ruff's to check
(the ``D`` rules, numpy convention, in ``pyproject.toml``; ``ruff check .`` runs before pytest).
"""
import argparse
import importlib.metadata
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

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


# --- the user docs: README.md, docs/, CHANGELOG.md, benchmarks/README.md -------------------------


#: the reference docs beside the code; their code blocks are checked here
REFERENCE = ["model.md", "optimizer.md", "files.md", "cli.md", "api.md", "glossary.md",
             "design-notes.md", "architecture.md", "README.md"]
#: the user docs: no tracker numbers in any of them
USER_DOCS = [ROOT / "README.md", ROOT / "CHANGELOG.md", ROOT / "benchmarks" / "README.md",
             *sorted((ROOT / "docs").glob("*.md"))]
USER_DOCS = [p for p in USER_DOCS if p.is_file()]  # test_the_reference_docs_and_changelog_exist checks them
#: the examples of docs/api.md run in tests/api/test_api.py (which checks their results too)
RUN_ELSEWHERE = {ROOT / "docs" / "api.md"}
#: a fenced block preceded by this comment is not run
NO_TEST = "<!-- no-test -->"
FENCE = re.compile(r"^(?P<pre>[^\n]*\n)?[ \t]*```(?P<lang>[\w-]*)[ \t]*\n(?P<body>.*?)^[ \t]*```[ \t]*$",
                   re.M | re.S)


def blocks(path: Path) -> list[tuple[str, str, bool, int]]:
    """The fenced code blocks of a Markdown file: (language, body, marked no-test, line)."""
    text = path.read_text()
    out, pos = [], 0
    while True:
        m = FENCE.search(text, pos)
        if m is None:
            return out
        pre = (m.group("pre") or "").strip()
        line = text.count("\n", 0, m.start("lang")) + 1
        out.append((m.group("lang"), m.group("body"), pre == NO_TEST, line))
        pos = m.end()


def doc_files() -> list[Path]:
    return [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def python_blocks():
    found = []
    for path in doc_files():
        for lang, body, skip, line in blocks(path):
            if lang == "python" and not skip and path not in RUN_ELSEWHERE:
                found.append(pytest.param(body, id=f"{path.relative_to(ROOT)}:{line}"))
    return found


def cli_parser() -> argparse.ArgumentParser:
    """The real ``qcar`` parser, found through the installed console script."""
    ep = next(e for e in importlib.metadata.entry_points(group="console_scripts") if e.name == "qcar")
    return importlib.import_module(ep.module).build_parser()


def subcommands() -> dict[str, argparse.ArgumentParser]:
    sub = next(a for a in cli_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


def command_lines() -> list:
    """Every ``qcar ...`` command line of the docs' console, shell and plain blocks."""
    found = []
    for path in [*doc_files(), ROOT / "studies" / "README.md", ROOT / "benchmarks" / "README.md"]:
        if not path.is_file():
            continue
        for lang, body, skip, line in blocks(path):
            if lang not in ("console", "sh", "bash", "shell", "") or skip:
                continue
            for i, text in enumerate(body.splitlines()):
                if lang == "console":
                    if not text.startswith("$ "):
                        continue
                    text = text[2:]
                for part in text.split("&&"):
                    part = part.strip()
                    if part.startswith("qcar "):
                        found.append(pytest.param(part, id=f"{path.relative_to(ROOT)}:{line + 1 + i}"))
    return found


def test_the_reference_docs_and_changelog_exist():
    for name in REFERENCE:
        assert (ROOT / "docs" / name).is_file(), f"docs/{name} is missing"
    assert (ROOT / "CHANGELOG.md").is_file() and (ROOT / "benchmarks" / "README.md").is_file()
    assert (ROOT / "studies" / "README.md").is_file()


def test_the_readme_is_short():
    lines = (ROOT / "README.md").read_text().splitlines()
    assert len(lines) < 300, f"README.md has {len(lines)} lines; the reference belongs in docs/"


def test_no_tracker_numbers_in_the_user_docs():
    """Users read what changed and why, not the tracker's numbers or commit hashes."""
    pattern = re.compile(r"\bissues?\s+#?\d+|(?<![\w&/])#\d+\b|`[0-9a-f]{7,40}`", re.I)
    hits = []
    for path in USER_DOCS:
        for n, line in enumerate(path.read_text().splitlines(), 1):
            hits += [f"{path.relative_to(ROOT)}:{n}: {m.group(0)}" for m in pattern.finditer(line)]
    assert hits == []


@pytest.mark.parametrize("body", python_blocks())
def test_python_blocks_run(body, tmp_path, monkeypatch):
    """Every ```python block of the README and docs/ runs as printed, in an empty folder."""
    monkeypatch.chdir(tmp_path)
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        exec(compile(body, "doc block", "exec"), {"__name__": "__doc_block__"})  # noqa: S102


def test_the_docs_have_python_and_command_blocks():
    assert python_blocks() and len(command_lines()) >= 6
    readme = {lang for lang, *_ in blocks(ROOT / "README.md")}
    assert {"python", "console"} <= readme
    assert '"api.md"' in (ROOT / "tests" / "api" / "test_api.py").read_text()  # runs docs/api.md


@pytest.mark.parametrize("line", command_lines())
def test_command_lines_parse(line):
    """Every ``qcar`` command line shown in the docs is accepted by the real parser."""
    argv = shlex.split(line, comments=True)[1:]
    try:
        args = cli_parser().parse_args(argv)
    except SystemExit as exc:  # the parser's one-line error, exit 2
        pytest.fail(f"`{line}` does not parse (exit {exc.code})")
    assert args.command == argv[0]


def test_every_cli_option_is_in_the_cli_reference():
    cli_md = ROOT / "docs" / "cli.md"
    text = cli_md.read_text() if cli_md.is_file() else ""
    missing = []
    for name, parser in subcommands().items():
        if f"### `qcar {name}`" not in text:
            missing.append(f"section qcar {name}")
        for action in parser._actions:
            for opt in action.option_strings:
                if opt not in ("-h", "--help") and f"`{opt}`" not in text:
                    missing.append(f"qcar {name} {opt}")
    assert missing == [], f"docs/cli.md does not document: {missing}"


def test_the_readme_model_output_is_what_qcar_model_prints():
    """A cheap command is run: the README shows its real output."""
    for lang, body, _, _ in blocks(ROOT / "README.md"):
        if lang == "console" and body.startswith("$ qcar model\n"):
            shown = body.split("\n", 1)[1].rstrip("\n")
            break
    else:
        pytest.fail("the README has no `qcar model` example")
    env = dict(os.environ, MPLBACKEND="Agg")
    run = subprocess.run([sys.executable, "-m", "qcar", "model"], capture_output=True, text=True, env=env,
                         check=True)
    assert run.stdout.rstrip("\n") == shown


def slug(heading: str) -> str:
    """GitHub's anchor of a Markdown heading."""
    text = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return text.replace(" ", "-")


def anchors(path: Path) -> set[str]:
    text = FENCE.sub("", path.read_text())
    return {slug(m.group(1)) for m in re.finditer(r"^#{1,6} +(.*?) *$", text, re.M)}


def test_the_docs_links_resolve():
    """Every relative link of the user docs names a file that exists, and a heading in it."""
    broken = []
    for path in [*USER_DOCS, ROOT / "studies" / "README.md"]:
        text = FENCE.sub("", path.read_text())
        for target in re.findall(r"\]\(([^)\s]+)\)", text):
            if re.match(r"[a-z]+:", target):
                continue
            file, _, anchor = target.partition("#")
            dest = (path.parent / file).resolve() if file else path
            if not dest.exists():
                broken.append(f"{path.relative_to(ROOT)}: {target}")
            elif anchor and dest.suffix == ".md" and anchor not in anchors(dest):
                broken.append(f"{path.relative_to(ROOT)}: {target} (no such heading)")
    assert broken == []
