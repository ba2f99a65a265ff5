"""Output folders: nothing taken over.

A study's --resume takes only its own folder; a run inside a folder that another
run replaces is refused (and the other way round); only qcar's own staging
folders are cleaned; a symlinked --out is refused; an unwritable --out is bad
input before any work.
"""
import json
import os
import shutil
from pathlib import Path

import pytest
from conftest import grid_study
from qcar.optimizer.cli import main
from test_safety import QUICK, killed_run, one_line_error, snapshot

GRID = grid_study()


@pytest.fixture
def no_simulation(monkeypatch):
    """Make every simulation and solve an error: the checks must come first."""
    import importlib

    from qcar.optimizer import driver

    sim_mod = importlib.import_module("qcar.models.linear")  # the module, not the lazy name

    def forbidden(*a, **k):
        raise AssertionError("worked before checking --out")

    monkeypatch.setattr(sim_mod, "simulate", forbidden)
    monkeypatch.setattr(driver, "optimize", forbidden)


# --------------------------------------------------------------------------- 1. --resume

def _result_folder(out: Path, study_json: str | None) -> None:
    """A folder with another command's result (optimize's files), and perhaps a study.json."""
    out.mkdir()
    for name in ("optimum.json", "report.md", "report.html"):
        (out / name).write_text(f"optimize's {name}\n")
    if study_json is not None:
        (out / "study.json").write_text(study_json)


@pytest.mark.parametrize("study_json", [
    None,                                                  # an optimize or simulate result
    "{not json",                                           # a garbage study.json
    "[]",
    "{}",
    '{"status": "complete", "study": {"name": "g"}}',      # no source: nothing says whose
])
def test_resume_refuses_a_folder_that_is_not_its_study(tmp_path, capsys, study_json):
    f = tmp_path / "g.toml"
    f.write_text(GRID)
    out = tmp_path / "r"
    _result_folder(out, study_json)
    before = snapshot(out)
    assert main(["study", str(f), "--out", str(out), "--quiet", "--resume", "--jobs", "1"]) == 2
    one_line_error(capsys, str(out))
    assert snapshot(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["g.toml", "r"]
    # --overwrite may still replace it, whole
    assert main(["study", str(f), "--out", str(out), "--quiet", "--overwrite", "--jobs", "1"]) == 0
    assert not (out / "optimum.json").exists() and (out / "cases.csv").is_file()


def test_resume_refuses_a_study_json_of_another_resolved_study(tmp_path, capsys):
    f = tmp_path / "g.toml"
    f.write_text(GRID)
    out = tmp_path / "r"
    assert main(["study", str(f), "--out", str(out), "--quiet", "--jobs", "1"]) == 0
    doc = json.loads((out / "study.json").read_text())
    del doc["study"]  # the resolved study is what --resume must match
    (out / "study.json").write_text(json.dumps(doc))
    before = snapshot(out)
    capsys.readouterr()
    assert main(["study", str(f), "--out", str(out), "--quiet", "--resume", "--jobs", "1"]) == 2
    one_line_error(capsys, str(out))
    assert snapshot(out) == before


# --------------------------------------------------------------------------- 2. nested folders

def test_overwrite_of_a_folder_with_a_live_run_inside_is_refused(tmp_path, capsys):
    from qcar.optimizer.output import OutputDir

    f = tmp_path / "g.toml"
    f.write_text(GRID)
    st = tmp_path / "st"
    assert main(["simulate", *QUICK, "--out", str(st / "done")]) == 0  # a committed result inside
    inner = OutputDir(st / "inner")  # a live run (qcar optimize --out st/inner), staging
    try:
        before = snapshot(st)
        capsys.readouterr()
        for cmd in (["study", str(f), "--quiet", "--jobs", "1"], ["simulate", *QUICK]):
            assert main([*cmd, "--out", str(st), "--overwrite"]) == 2
            one_line_error(capsys, str(st / "inner"), "in use", f"pid {os.getpid()}")  # the run named
            assert snapshot(st) == before and inner.stage.is_dir()
    finally:
        inner.close()
    # no live run inside: the committed result below is part of the folder, replaced whole
    assert main(["simulate", *QUICK, "--out", str(st), "--overwrite"]) == 0
    assert not (st / "done").exists() and (st / "metrics.json").is_file()


def test_a_run_inside_a_folder_that_a_live_run_owns_is_refused(tmp_path, capsys):
    from qcar.optimizer.output import OutputDir

    outer = OutputDir(tmp_path / "st", overwrite=True)  # e.g. qcar study --out st --overwrite
    try:
        assert main(["simulate", *QUICK, "--out", str(tmp_path / "st" / "inner")]) == 2
        one_line_error(capsys, str(tmp_path / "st"), "another qcar run")
        assert not (tmp_path / "st").exists()
    finally:
        outer.close()


def test_a_run_whose_folder_vanished_before_its_commit_fails(tmp_path, capsys, monkeypatch):
    from qcar.optimizer import output

    real = output.replace_folder

    def parent_gone(stage, target, *a, **k):
        shutil.rmtree(target.parent)  # another program deleted the parent meanwhile
        return real(stage, target, *a, **k)

    monkeypatch.setattr(output, "replace_folder", parent_gone)
    assert main(["simulate", *QUICK, "--out", str(tmp_path / "p" / "o")]) == 1
    cap = capsys.readouterr()
    assert "wrote" not in cap.out
    line = cap.err.strip()
    assert len(line.splitlines()) == 1 and "no longer exists" in line and "internal error" not in line, line


# --------------------------------------------------------------------------- 3. staging markers

def test_only_qcars_own_staging_folders_are_cleaned(tmp_path, capsys):
    notes = tmp_path / ".notes.qcar-stage-keep"  # a user's folder with a stage-like name
    notes.mkdir()
    (notes / "todo.txt").write_text("mine")
    forged = tmp_path / ".o.qcar-stage-x1"  # not on any run's record
    forged.mkdir()
    stale = killed_run(tmp_path / "o")
    assert main(["simulate", *QUICK, "--out", str(tmp_path / "o")]) == 0
    assert not stale.exists()
    assert (notes / "todo.txt").read_text() == "mine" and forged.is_dir()
    # --out may not take a stage-like or lock-like name
    capsys.readouterr()
    for name in (".x.qcar-stage-1", "x.qcar-stage-1", ".x.qcar-lock"):
        assert main(["simulate", *QUICK, "--out", str(tmp_path / name)]) == 2
        one_line_error(capsys, "qcar's own")
        assert not (tmp_path / name).exists()


# --------------------------------------------------------------------------- 4. symlinks

def test_a_symlinked_out_is_refused(tmp_path, capsys, no_simulation):
    real = tmp_path / "real"
    real.mkdir()
    (real / "old.txt").write_text("old")
    link = tmp_path / "link"
    link.symlink_to(real)
    for extra in ([], ["--overwrite"]):
        assert main(["simulate", *QUICK, "--out", str(link), *extra]) == 2
        one_line_error(capsys, "symbolic link")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link", "real"]
    assert link.is_symlink() and sorted(p.name for p in real.iterdir()) == ["old.txt"]


def test_a_symlinked_parent_folder_is_fine(tmp_path):
    real = tmp_path / "real"
    real.mkdir()
    (tmp_path / "link").symlink_to(real)
    assert main(["simulate", *QUICK, "--out", str(tmp_path / "link" / "o")]) == 0
    assert (real / "o" / "metrics.json").is_file()
    assert sorted(p.name for p in real.iterdir()) == ["o"]


# --------------------------------------------------------------------------- 5. unwritable --out

@pytest.mark.parametrize("target,needle", [
    ("LONG", "bytes long"),              # a name over 255 characters
    ("MAX", "bytes long"),               # 250: fits, but its hidden siblings would not
    ("/proc/qcar-x", "/proc"),           # the lock file cannot be created
    ("/sys/qcar-x", "/sys"),
    ("/proc/qcar-x/y", "/proc"),         # nor the folder above it
])
def test_an_unwritable_out_is_bad_input_before_any_work(tmp_path, capsys, no_simulation, target, needle):
    target = {"LONG": str(tmp_path / ("n" * 300)), "MAX": str(tmp_path / ("n" * 250))}.get(target, target)
    for cmd in (["simulate"], ["optimize", "--method", "shooting"]):
        assert main([*cmd, *QUICK, "--out", target]) == 2
        one_line_error(capsys, needle)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("target", ["/proc/qcar-x", "n" * 300])
def test_an_unwritable_study_folder_is_bad_input_before_any_case(tmp_path, capsys, monkeypatch, target):
    from qcar.optimizer.study import runner

    def forbidden(*a, **k):
        raise AssertionError("ran a case before checking --out")

    monkeypatch.setattr(runner, "run_task", forbidden)
    f = tmp_path / "g.toml"
    f.write_text(GRID)
    monkeypatch.chdir(tmp_path)
    assert main(["study", str(f), "--out", target, "--quiet", "--jobs", "1"]) == 2
    one_line_error(capsys, "--out")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["g.toml"]


def test_a_mount_point_is_refused_before_any_work(tmp_path, capsys, no_simulation):
    assert os.path.ismount("/proc")
    assert main(["simulate", *QUICK, "--out", "/proc", "--overwrite"]) == 2
    one_line_error(capsys, "mount point")
    assert not [p for p in Path("/").iterdir() if p.name.startswith(".proc.qcar")]


def test_a_study_folder_that_cannot_be_written_in_place_is_refused_before_any_case(
        tmp_path, capsys, monkeypatch):
    import tempfile

    from qcar.optimizer.study import runner

    f = tmp_path / "g.toml"
    f.write_text(GRID)
    out = tmp_path / "r"
    assert main(["study", str(f), "--out", str(out), "--quiet", "--jobs", "1"]) == 0
    before = snapshot(out)
    real = tempfile.mkstemp

    def read_only(*a, dir=None, **k):  # the folder is read-only (simulated: the tests may run as root)
        if dir is not None and Path(dir) == out:
            raise PermissionError(13, "Permission denied", str(dir))
        return real(*a, dir=dir, **k)

    monkeypatch.setattr(tempfile, "mkstemp", read_only)
    monkeypatch.setattr(runner, "run_task", lambda task: (_ for _ in ()).throw(AssertionError("ran")))
    capsys.readouterr()
    assert main(["study", str(f), "--out", str(out), "--quiet", "--jobs", "1", "--resume"]) == 2
    one_line_error(capsys, "cannot be written", "Permission denied")
    assert snapshot(out) == before
