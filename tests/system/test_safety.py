"""Nothing lost, nothing mixed, nothing mislabelled (issue 11).

Output folders (non-empty --out, --overwrite swaps whole folders, the lock,
stale staging, permissions, unwritable --out), study folder ownership, Ctrl-C
(exit 130, nothing committed, inside IPOPT too), workers that die with their
parent, a closed stdout, non-finite metrics, allowed designs with undefined
stationary values, and the same bytes from the same inputs.
"""
import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import grid_study, qcar
from qcar.optimizer.cli import main

QUICK = ["--duration", "1", "--lead-in", "0.5"]


def snapshot(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` (hidden ones included) and its bytes."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def one_line_error(capsys, *needles):
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    for n in needles:
        assert n in lines[0], (n, lines[0])
    return lines[0]


GRID = grid_study()


# --------------------------------------------------------------------------- output folders

def test_non_empty_out_needs_overwrite_and_overwrite_replaces_the_whole_folder(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["simulate", *QUICK, "--out", str(out)]) == 0
    (out / "mine.txt").write_text("a colleague's notes")
    before = snapshot(out)
    capsys.readouterr()
    assert main(["simulate", *QUICK, "--road", "step:h=0.05", "--out", str(out)]) == 2
    one_line_error(capsys, "not empty", "--overwrite")
    assert snapshot(out) == before
    assert main(["simulate", *QUICK, "--road", "step:h=0.05", "--out", str(out), "--overwrite"]) == 0
    after = snapshot(out)
    assert "mine.txt" not in after  # replaced, never merged
    assert json.loads(after["metrics.json"])["scenario"]["road"] == "step:h=0.05"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]  # no staging or lock left beside it


def test_a_failed_optimize_overwrite_leaves_nothing_of_the_old_run(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["simulate", *QUICK, "--out", str(out)]) == 0
    # an infeasible optimisation into the same folder: only its own files remain
    rc = main(["optimize", *QUICK, "--method", "shooting", "--limit", "susp_defl=1e-6",
               "--out", str(out), "--overwrite"])
    assert rc == 1
    names = sorted(p.name for p in out.iterdir())
    assert "timeseries.csv" not in names and "metrics.json" not in names
    assert "optimum.json" in names and "optimal.csv" not in names


def test_a_second_run_on_a_locked_folder_is_refused(tmp_path, capsys):
    from qcar.optimizer.output import FolderLock

    out = tmp_path / "o"
    held = FolderLock(out)  # another run holds it (flock: per open file, so this process counts)
    try:
        r = qcar("simulate", *QUICK, "--out", str(out))
        assert r.returncode == 2, r.stderr
        assert "in use" in r.stderr and len(r.stderr.strip().splitlines()) == 1
        assert not out.exists()
    finally:
        held.release()
    assert main(["simulate", *QUICK, "--out", str(out)]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]


def killed_run(target: Path) -> Path:
    """What kill -9 of a run staging into ``target`` leaves: its staging folder, on
    record in its lock file, whose lock the kernel has dropped."""
    from qcar.optimizer.output import OutputDir

    od = OutputDir(target)
    (od.stage / "optimum.json").write_text("{}")
    os.close(od.lock.fd)  # the process is gone: the flock goes with it, nothing is cleaned up
    od.lock.fd = None
    return od.stage


def test_stale_staging_of_a_killed_run_is_cleaned_but_a_live_one_is_kept(tmp_path):
    from qcar.optimizer.output import OutputDir

    stale_mine = killed_run(tmp_path / "o")
    stale_other = killed_run(tmp_path / "x")
    live = OutputDir(tmp_path / "busy")  # a live run, staging
    try:
        assert main(["simulate", *QUICK, "--out", str(tmp_path / "o")]) == 0
        assert not stale_mine.exists() and not stale_other.exists()
        assert live.stage.exists()
    finally:
        live.close()


@pytest.mark.parametrize("mask", [0o022, 0o002])
def test_results_follow_the_umask(tmp_path, mask):
    old = os.umask(mask)
    try:
        assert main(["simulate", *QUICK, "--out", str(tmp_path / "a" / "b")]) == 0
    finally:
        os.umask(old)
    for p in [tmp_path / "a", tmp_path / "a" / "b", *(tmp_path / "a" / "b").iterdir()]:
        want = (0o777 if p.is_dir() else 0o666) & ~mask
        assert p.stat().st_mode & 0o777 == want, (p.name, oct(p.stat().st_mode))


def test_unwritable_out_is_found_before_any_solve(tmp_path, capsys, monkeypatch):
    from qcar.optimizer import driver, pareto

    def no_solve(*a, **k):
        raise AssertionError("solved before checking --out")

    monkeypatch.setattr(driver, "optimize", no_solve)
    monkeypatch.setattr(pareto, "compute", no_solve)
    afile = tmp_path / "afile"
    afile.write_text("x")
    for cmd in (["optimize"], ["pareto", "--tradeoff", "susp_defl"]):
        assert main([*cmd, *QUICK, "--out", str(afile / "sub")]) == 2
        one_line_error(capsys, "not a folder")
        assert main([*cmd, *QUICK, "--out", str(afile)]) == 2
        one_line_error(capsys, "not a folder")
        assert main([*cmd, *QUICK, "--out", ""]) == 2
        one_line_error(capsys, "--out")
    # a read-only folder (simulated: the tests may run as root, who may write anywhere)
    ro = tmp_path / "ro"
    ro.mkdir()
    real = os.access
    monkeypatch.setattr(os, "access", lambda p, m, **k: False if Path(p) == ro else real(p, m, **k))
    assert main(["optimize", *QUICK, "--out", str(ro / "new")]) == 2
    one_line_error(capsys, "not writable")
    monkeypatch.chdir(ro)  # a read-only working directory and the default results/ folder
    assert main(["optimize", *QUICK]) == 2
    one_line_error(capsys, "not writable")
    assert list(ro.iterdir()) == [] and sorted(p.name for p in tmp_path.iterdir()) == ["afile", "ro"]


# --------------------------------------------------------------------------- study folders

def test_study_rerun_needs_resume_or_overwrite_and_overwrite_keeps_the_old_until_complete(
        tmp_path, capsys, monkeypatch):
    from qcar.optimizer.study import run as run_mod

    f = tmp_path / "g.toml"
    f.write_text(GRID)
    out = tmp_path / "r"
    assert main(["study", str(f), "--out", str(out), "--quiet"]) == 0
    doc = json.loads((out / "study.json").read_text())
    assert doc["source"] == {"file": str(f.resolve()),
                             "sha256": hashlib.sha256(f.read_bytes()).hexdigest()}
    before = snapshot(out)
    capsys.readouterr()
    assert main(["study", str(f), "--out", str(out), "--quiet"]) == 2
    one_line_error(capsys, "--resume", "--overwrite")
    assert snapshot(out) == before
    # --overwrite interrupted half way: the finished study is untouched, nothing is left beside it
    real = run_mod.run_cases

    def interrupted(study, work, *a, **k):
        assert work != out  # the new run works in a staging folder
        raise KeyboardInterrupt

    monkeypatch.setattr(run_mod, "run_cases", interrupted)
    assert main(["study", str(f), "--out", str(out), "--quiet", "--overwrite"]) == 130
    assert "interrupted" in capsys.readouterr().err
    assert snapshot(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["g.toml", "r"]
    monkeypatch.setattr(run_mod, "run_cases", real)
    (out / "stray.txt").write_text("x")
    assert main(["study", str(f), "--out", str(out), "--quiet", "--overwrite"]) == 0
    assert not (out / "stray.txt").exists()
    assert (out / "cases.csv").read_bytes() == before["cases.csv"]
    assert main(["study", str(f), "--out", str(out), "--quiet", "--overwrite", "--resume"]) == 2


def test_two_study_files_with_the_same_stem_do_not_share_a_folder(tmp_path, capsys, monkeypatch):
    for d in ("a", "b"):
        (tmp_path / d).mkdir()
    (tmp_path / "a" / "grid.toml").write_text(GRID.replace('name = "g"\n', ""))
    (tmp_path / "b" / "grid.toml").write_text(GRID.replace('name = "g"\n', "").replace("2100", "2500"))
    monkeypatch.chdir(tmp_path)
    assert main(["study", "a/grid.toml", "--quiet"]) == 0
    before = snapshot(tmp_path / "results" / "grid")
    capsys.readouterr()
    for extra in ([], ["--resume"]):
        assert main(["study", "b/grid.toml", "--quiet", *extra]) == 2
        one_line_error(capsys, "belongs to another study", str((tmp_path / "a" / "grid.toml").resolve()))
    assert snapshot(tmp_path / "results" / "grid") == before


def test_a_rejected_resume_writes_nothing(tmp_path, capsys):
    f = tmp_path / "g.toml"
    f.write_text(GRID)
    out = tmp_path / "r"
    assert main(["study", str(f), "--out", str(out), "--quiet", "--jobs", "1"]) == 0  # this study's folder
    (out / "cases.csv").write_text("case_id,something_else\n0,1\n")
    capsys.readouterr()
    before = snapshot(out)
    assert main(["study", str(f), "--out", str(out), "--quiet", "--resume"]) == 2
    one_line_error(capsys, "columns")
    assert snapshot(out) == before


# --------------------------------------------------------------------------- Ctrl-C, workers, pipes

def test_ctrl_c_inside_ipopt_is_interrupted_not_failed(tmp_path, capsys, monkeypatch):
    """A SIGINT delivered from IPOPT's own iteration callback (CasADi), as a Ctrl-C
    mid-solve is: exit 130, one line, nothing committed."""
    import casadi as ca
    from qcar.optimizer import collocation

    class KillAt(ca.Callback):
        def __init__(self, nx, ng, at):
            ca.Callback.__init__(self)
            self.nx, self.ng, self.at, self.calls = nx, ng, at, 0
            self.construct("kill_at", {})

        def get_n_in(self):
            return ca.nlpsol_n_out()

        def get_n_out(self):
            return 1

        def get_name_in(self, i):
            return ca.nlpsol_out(i)

        def get_name_out(self, i):
            return "ret"

        def get_sparsity_in(self, i):
            n = ca.nlpsol_out(i)
            if n in ("f",):
                return ca.Sparsity.scalar()
            if n in ("x", "lam_x"):
                return ca.Sparsity.dense(self.nx)
            if n in ("g", "lam_g"):
                return ca.Sparsity.dense(self.ng)
            return ca.Sparsity(0, 0)

        def eval(self, arg):
            self.calls += 1
            if self.calls == self.at:
                os.kill(os.getpid(), signal.SIGINT)
            return [0]

    real = ca.nlpsol
    keep = []

    def nlpsol(name, plugin, nlp, opts):
        cb = KillAt(nlp["x"].numel(), nlp["g"].numel(), at=3)
        keep.append(cb)
        return real(name, plugin, nlp, {**opts, "iteration_callback": cb})

    monkeypatch.setattr(collocation.ca, "nlpsol", nlpsol)
    out = tmp_path / "o"
    # a cold solve from the nominal design: more than 3 IPOPT iterations
    rc = main(["optimize", *QUICK, "--grid-rate", "50", "--global", "off", "--out", str(out)])
    assert any(cb.calls >= 3 for cb in keep)  # the signal did arrive inside a solve
    assert rc == 130
    err = capsys.readouterr().err
    assert err.strip().splitlines()[-1] == "qcar optimize: interrupted", err
    assert "failed" not in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


def test_the_sigint_handler_is_installed_before_the_heavy_imports():
    probe = (
        "import signal, sys\n"
        "class Finder:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name == 'numpy':\n"
        "            h = signal.getsignal(signal.SIGINT)\n"
        "            print(getattr(h, '__module__', None))\n"
        "            sys.meta_path.remove(self)\n"
        "        return None\n"
        "sys.meta_path.insert(0, Finder())\n"
        "import qcar.optimizer.cli\n"
        "qcar.optimizer.cli.build_parser()\n"
        "import numpy\n")  # whenever numpy comes first: the handler is already there
    r = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["qcar.optimizer.execution.process"]
    # and a SIGINT before main() runs is "interrupted", exit 130, no traceback
    r = subprocess.run([sys.executable, "-c",
                        "import os, signal, qcar.optimizer.cli\n"
                        "os.kill(os.getpid(), signal.SIGINT)\nimport time; time.sleep(5)\n"],
                       capture_output=True, text=True)
    assert r.returncode == 130 and r.stderr == "qcar: interrupted\n", r.stderr


def test_study_workers_die_with_their_parent(tmp_path):
    f = tmp_path / "long.toml"
    f.write_text('kind = "grid"\nbatch = 1\n[scenario]\nduration_s = 30.0\n[[vary]]\nname = "b2"\n'
                 "values = [1000, 1200, 1400, 1550, 1700, 1900]\n")
    p = subprocess.Popen([sys.executable, "-m", "qcar", "study", str(f), "--out", str(tmp_path / "o"),
                          "--quiet", "--jobs", "2"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    kids: list[str] = []
    t0 = time.time()
    try:
        while time.time() - t0 < 120 and len(kids) < 2 and p.poll() is None:
            try:
                kids = Path(f"/proc/{p.pid}/task/{p.pid}/children").read_text().split()
            except OSError:
                pass
            time.sleep(0.05)
    finally:
        p.kill()
        p.wait()
    assert len(kids) == 2, "the study started no worker processes"

    def alive(pid):
        try:
            return Path(f"/proc/{pid}/stat").read_text().split()[2] not in ("Z", "X")
        except OSError:
            return False

    t0 = time.time()
    while time.time() - t0 < 10 and any(alive(k) for k in kids):
        time.sleep(0.05)
    left = [k for k in kids if alive(k)]
    for k in left:
        os.kill(int(k), signal.SIGKILL)
    assert not left, f"workers {left} outlived their killed parent"


def test_a_closed_stdout_ends_quietly(tmp_path):
    p = subprocess.Popen([sys.executable, "-m", "qcar", "simulate", *QUICK, "--out", str(tmp_path / "o")],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    p.stdout.close()  # the reader is gone before the summary is printed (qcar simulate | head -0)
    err = p.stderr.read().decode()
    assert p.wait() == 141 and err == ""
    assert (tmp_path / "o" / "metrics.json").is_file()  # the result was complete before printing


# --------------------------------------------------------------------------- values

def test_a_non_finite_comfort_metric_is_never_labelled(tmp_path, capsys):
    import numpy as np

    # figures are computed scaled by the record's peak, so only a figure above 1.8e308 itself
    # overflows: the VDV of 10 s of a 1.7e308 m/s^2 sine at 6.3 Hz, (3/8 |Wk|^4 T)^(1/4) = 1.6 times that
    t = np.arange(0, 10, 0.001)
    f = tmp_path / "big.csv"
    np.savetxt(f, np.c_[t, 1.7e308 * np.sin(2 * np.pi * 6.3 * t)], delimiter=",", header="t,a",
               comments="", fmt="%.17g")
    for extra in ([], ["--json"]):
        assert main(["comfort", str(f), *extra]) == 1
        cap = capsys.readouterr()
        assert cap.out == ""
        line = cap.err.strip()
        assert len(line.splitlines()) == 1 and "seat.vdv" in line and "not finite" in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["big.csv"]


# a step whose response itself overflows (tyre force kt h > 1.8e308); a 1e300 step's metrics are
# finite and correct, as r.m.s. values are computed scaled by the signal's peak
@pytest.mark.parametrize("args", [["--set", "kt=1e300"], ["--road", "step:h=1e305"]])
def test_an_overflowing_design_is_refused_before_writing(tmp_path, capsys, args):
    assert main(["simulate", *QUICK, *args, "--out", str(tmp_path / "o")]) == 1
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "not finite" in err, err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("args", [["--set", "b1=0", "--set", "b2=0"], ["--set", "k1=0", "--set", "b1=0"],
                                  ["--model", "qc2", "--set", "b2=0"]])
def test_allowed_designs_without_a_stationary_state_show_n_a(tmp_path, capsys, args):
    """Undamped modes have no stationary covariance: the stationary values are
    n/a (null), the time-domain metrics are finite, exit 0, no stderr."""
    out = tmp_path / "o"
    assert main(["simulate", *QUICK, *args, "--out", str(out)]) == 0
    cap = capsys.readouterr()
    # physical-validity warnings (tyre lift-off of an undamped car) are allowed; nothing else
    assert all(ln.startswith("qcar simulate: warning: ") for ln in cap.err.splitlines()), cap.err
    line = next(ln for ln in cap.out.splitlines() if "stationary seat a_w" in ln)
    assert line.split()[-2] == "n/a", line
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["stationary"]["seat_wrms"] is None
    assert doc["seat"]["wrms"] >= 0 and doc["body"]["wrms"] > 0 and doc["seat"]["comfort"]


def test_two_identical_optimize_runs_give_the_same_bytes_except_timings(tmp_path):
    snaps = []
    for d in ("a", "b"):
        assert main(["optimize", *QUICK, "--grid-rate", "100", "--out", str(tmp_path / d)]) in (0, 1)
        snaps.append(snapshot(tmp_path / d))
    a, b = snaps
    assert "optimum.json" in a and "timings.json" in a
    ta, tb = json.loads(a.pop("timings.json")), json.loads(b.pop("timings.json"))
    assert set(ta) == set(tb) >= {"wall_s", "build_s"}
    assert a == b


# --------------------------------------------------------------------------- bad input before any work

@pytest.mark.parametrize("args,needles", [
    (["--duration", "1e9"], ["samples", "GB"]),
    (["--dt", "1e-9"], ["samples", "GB"]),
    (["--lead-in", "1e9"], ["samples", "GB"]),
    (["--road", "iso8608:C,dn=1e-9"], ["harmonics", "GB"]),
    (["--road", "iso8608:C,nmax=1e9"], ["harmonics", "GB"]),
])
def test_sizes_are_estimated_up_front(tmp_path, capsys, args, needles):
    for cmd in (["simulate"], ["optimize", "--method", "shooting"]):
        assert main([*cmd, *args, "--out", str(tmp_path / "o")]) == 2
        one_line_error(capsys, *needles)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("config,needles", [
    ("design = 5\n", ["design", "5"]),
    ("design = [1, 2]\n", ["design", "[1, 2]"]),
    ("[limits]\nsusp_defl = true\n", ["susp_defl", "boolean"]),
    ("[scenario]\nspeed_kmh = true\n", ["speed_kmh", "number"]),
    ("[parameters]\nb1 = false\n", ["b1", "boolean"]),
    ("[bounds]\nb1 = [true, 2000]\n", ["b1", "boolean"]),
    ("[grid]\ndegree = true\n", ["degree"]),
    ("[scenario]\nroad = 5\n", ["road"]),
])
def test_config_types_are_checked(tmp_path, capsys, config, needles):
    f = tmp_path / "c.toml"
    f.write_text(config)
    assert main(["optimize", "--config", str(f), "--out", str(tmp_path / "o")]) == 2
    one_line_error(capsys, *needles)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.toml"]


def test_empty_values_are_not_defaults(tmp_path, capsys):
    assert main(["optimize", "--design", "", "--out", str(tmp_path / "o")]) == 2
    one_line_error(capsys, "--design")
    for bad in ("", ".", "..", str(tmp_path / "x" / "..")):
        assert main(["simulate", "--out", bad, "--overwrite"]) == 2
        one_line_error(capsys, "--out")
    assert list(tmp_path.iterdir()) == []


TEN = ", ".join(str(1000 + i) for i in range(10))
STUDY_BAD = [
    ('kind = "optimize"\n[optimize]\nlimits.susp_defl = 0\n', ["susp_defl", "> 0"]),
    ('kind = "optimize"\n[optimize]\nlimits.susp_defl = -1\n', ["susp_defl", "> 0"]),
    ('kind = "optimize"\n[optimize]\nlimits.bogus = 1\n', ["bogus"]),
    ('kind = "optimize"\n[optimize]\nlimits.susp_defl = true\n', ["susp_defl", "number"]),
    ('kind = "optimize"\n[optimize]\nmethod = "newton"\n', ["newton"]),
    ('kind = "optimize"\nmodel = "qc2"\n[optimize]\ndesign = ["b2"]\nlimits.seat_defl = 0.01\n',
     ["seat_defl", "qc2"]),
    ('kind = "grid"\n' + "".join(f'[[vary]]\nname = "{n}"\nvalues = [{TEN}]\n'
                                 for n in ("mp", "ms", "mu", "b1", "b2", "k1", "k2")), ["1e+07 cases"]),
    ('kind = "grid"\n[scenario]\nduration_s = 1e9\n[[vary]]\nname = "b2"\nvalues = [1]\n', ["samples"]),
]


@pytest.mark.parametrize("text,needles", STUDY_BAD)
def test_bad_study_settings_are_caught_before_any_work(tmp_path, capsys, text, needles):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    assert main(["study", str(f), "--out", str(tmp_path / "o")]) == 2
    one_line_error(capsys, "bad.toml", *needles)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml"]


def test_a_zero_nominal_gets_bounds_from_the_model_and_optimizes(tmp_path, capsys):
    from conftest import problem_of
    from qcar.models.scenario import Scenario
    from qcar.models.vehicle import get_model

    prob = problem_of(model="seat3", parameters={"b2": 0.0}, scenario=Scenario(duration_s=1.0, lead_in_s=0.5))
    assert prob.bounds["b2"] == (0.0, 2 * get_model("seat3").nominal["b2"])
    out = tmp_path / "o"
    rc = main(["optimize", *QUICK, "--set", "b2=0", "--method", "shooting", "--out", str(out)])
    cap = capsys.readouterr()
    # no error: stderr holds at most validation findings, each a warning line
    assert rc == 0 and all(ln.startswith("qcar optimize: warning: ") for ln in cap.err.splitlines()), cap.err
    doc = json.loads((out / "optimum.json").read_text())
    assert doc["bounds"]["b2"] == [0.0, 3100.0]
    assert 0 <= doc["parameters"]["b2"] <= 3100 and doc["status"] == "optimal"
    # an undamped suspension is far from optimal: the optimum adds damping and gains comfort
    assert doc["parameters"]["b2"] > 100 and doc["objective"]["optimal"] < doc["objective"]["nominal"]


def test_an_overflowing_start_is_refused_before_optimizing(tmp_path, capsys):
    assert main(["optimize", *QUICK, "--set", "kt=1e300", "--method", "shooting",
                 "--out", str(tmp_path / "o")]) == 1
    one_line_error(capsys, "not finite")
    assert list(tmp_path.iterdir()) == []


def test_the_collocation_size_is_checked_before_building(tmp_path, capsys, monkeypatch):
    from qcar.optimizer import globalsearch

    def no_search(*a, **k):
        raise AssertionError("the global phase ran before the grid size was checked")

    monkeypatch.setattr(globalsearch, "search", no_search)  # checked before any simulation
    assert main(["optimize", "--grid-rate", "2000", "--duration", "100", "--out", str(tmp_path / "o")]) == 2
    one_line_error(capsys, "points", "million NLP variables")
    assert list(tmp_path.iterdir()) == []


def test_an_overflowing_study_case_is_an_unlabelled_error_row(tmp_path, capsys):
    import csv

    f = tmp_path / "k.toml"
    f.write_text('kind = "grid"\n[scenario]\nduration_s = 1.0\nlead_in_s = 0.5\n'
                 '[[vary]]\nname = "kt"\nvalues = [190000, 1e300]\n')
    assert main(["study", str(f), "--out", str(tmp_path / "r"), "--quiet", "--jobs", "1"]) == 0
    rows = list(csv.DictReader((tmp_path / "r" / "cases.csv").open()))
    assert rows[0]["error"] == "" and rows[0]["seat_comfort"]
    assert "not finite" in rows[1]["error"] and rows[1]["seat_comfort"] == ""
