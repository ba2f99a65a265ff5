"""Ctrl-C: nothing half-said.

Before the commit a SIGINT is ``interrupted``, exit 130 and nothing committed;
after it the run has succeeded (exit 0) whatever arrives; a study interrupted in
its finishing steps says ``interrupted`` in study.json; an interrupt that lands
where Python cannot raise it prints nothing but ``interrupted``; a resumed study
is the uninterrupted run's bytes.
"""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from conftest import grid_study
from qcar.optimizer.cli import main
from test_safety import QUICK, snapshot

GRID = grid_study(batch=1)  # three batches: an interrupt can land between them


def python(code: str, env: dict | None = None, **kw):
    return subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env={**os.environ, **(env or {})}, **kw)


# --------------------------------------------------------------------------- after the commit

def test_ctrl_c_during_the_overwrite_swap_is_after_the_commit(tmp_path, capsys, monkeypatch):
    from qcar.optimizer import output

    out = tmp_path / "o"
    assert main(["simulate", *QUICK, "--out", str(out)]) == 0
    real = output._exchange

    def swap_then_sigint(a, b):
        done = real(a, b)
        signal.raise_signal(signal.SIGINT)  # arrives while the swap holds SIGINT off
        return done

    monkeypatch.setattr(output, "_exchange", swap_then_sigint)
    capsys.readouterr()
    assert main(["simulate", *QUICK, "--road", "step:h=0.05", "--out", str(out), "--overwrite"]) == 0
    cap = capsys.readouterr()
    assert "interrupted" not in cap.err and "wrote" in cap.out
    assert json.loads((out / "metrics.json").read_text())["scenario"]["road"] == "step:h=0.05"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]


def test_ctrl_c_right_after_a_commit_is_a_success(tmp_path, capsys, monkeypatch):
    from qcar.optimizer import output

    real = output.replace_folder

    def commit_then_sigint(*a, **k):
        real(*a, **k)
        signal.raise_signal(signal.SIGINT)

    monkeypatch.setattr(output, "replace_folder", commit_then_sigint)
    assert main(["simulate", *QUICK, "--out", str(tmp_path / "o")]) == 0
    cap = capsys.readouterr()
    assert "interrupted" not in cap.err and "wrote" in cap.out
    assert (tmp_path / "o" / "metrics.json").is_file()


AFTER_COMMIT = """
import os, pathlib, sys, time
from qcar.optimizer import output
from qcar.optimizer.cli import main

real = output.OutputDir.commit

def commit(self, *a, **k):
    target = real(self, *a, **k)
    pathlib.Path(os.environ["MARK"]).write_text("committed")
    sent = pathlib.Path(os.environ["SENT"])
    for _ in range(12000):  # the test sends SIGINT, then says so (bounded: 120 s)
        if sent.exists():
            break
        time.sleep(0.01)
    for _ in range(10):  # the handler runs at the next bytecode of the main thread
        time.sleep(0.01)
    return target

output.OutputDir.commit = commit
sys.argv = ["qcar", "simulate", "--duration", "1", "--lead-in", "0.5", "--out", os.environ["OUT"]]
sys.exit(main())
"""

AT_EXIT = """
import os, signal, sys, time
from qcar.optimizer.cli import main

sys.argv = ["qcar", "simulate", "--duration", "1", "--lead-in", "0.5", "--out", os.environ["OUT"]]
status = main()
os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C while the process ends
time.sleep(0.05)
sys.exit(status)
"""


def test_a_real_sigint_after_the_commit_or_at_exit_changes_nothing(tmp_path):
    env = {"OUT": str(tmp_path / "o"), "MARK": str(tmp_path / "mark"), "SENT": str(tmp_path / "sent")}
    p = python(AFTER_COMMIT, env)
    try:
        t0 = time.time()
        while not (tmp_path / "mark").exists() and p.poll() is None and time.time() - t0 < 180:
            time.sleep(0.01)
        assert (tmp_path / "mark").exists(), p.communicate()[1]
        p.send_signal(signal.SIGINT)
        (tmp_path / "sent").write_text("sent")
        out, err = p.communicate(timeout=180)
    finally:
        p.kill()
    assert p.returncode == 0, err
    assert "interrupted" not in err and "wrote" in out
    assert (tmp_path / "o" / "metrics.json").is_file()
    p = python(AT_EXIT, {"OUT": str(tmp_path / "o2")})
    out, err = p.communicate(timeout=180)
    assert p.returncode == 0 and err == "", (p.returncode, err)
    assert (tmp_path / "o2" / "metrics.json").is_file()


# --------------------------------------------------------------------------- before the commit

UNRAISABLE = """
import signal, sys
from qcar.optimizer.commands import simulate as cmd
from qcar.optimizer.cli import main

real = cmd.write_plots

class Callback:
    def __del__(self):  # a callback whose exceptions Python ignores (as matplotlib's are)
        signal.raise_signal(signal.SIGINT)

def write_plots(*a, **k):
    Callback()
    return real(*a, **k)

cmd.write_plots = write_plots
sys.exit(main(["simulate", "--duration", "1", "--lead-in", "0.5", "--out", sys.argv[1]]))
"""


def test_an_interrupt_python_cannot_raise_is_deferred_not_printed(tmp_path):
    p = subprocess.run([sys.executable, "-c", UNRAISABLE, str(tmp_path / "o")], capture_output=True,
                       text=True, timeout=180)
    assert p.returncode == 130 and p.stderr == "qcar simulate: interrupted\n", p.stderr
    assert list(tmp_path.iterdir()) == []


def test_a_study_interrupted_in_its_finishing_steps_says_interrupted(tmp_path, capsys, monkeypatch):
    from qcar.optimizer.study import run as run_mod

    f = tmp_path / "g.toml"
    f.write_text(GRID)
    full = tmp_path / "full"
    assert main(["study", str(f), "--out", str(full), "--quiet", "--jobs", "1"]) == 0
    real = run_mod.report.write_plots

    def sigint_then_plot(*a, **k):  # every row is in; the plots and the report are not
        signal.raise_signal(signal.SIGINT)
        return real(*a, **k)

    out = tmp_path / "r"
    monkeypatch.setattr(run_mod.report, "write_plots", sigint_then_plot)
    capsys.readouterr()
    assert main(["study", str(f), "--out", str(out), "--quiet", "--jobs", "1"]) == 130
    assert capsys.readouterr().err == "qcar study: interrupted\n"
    assert json.loads((out / "study.json").read_text())["status"] == "interrupted"
    assert (out / "cases.csv").read_text().count("\n") == 4
    monkeypatch.setattr(run_mod.report, "write_plots", real)
    assert main(["study", str(f), "--out", str(out), "--quiet", "--jobs", "1", "--resume"]) == 0
    assert "3 resumed" in capsys.readouterr().out
    assert snapshot(out) == snapshot(full)


def test_a_resumed_study_is_the_uninterrupted_runs_bytes(tmp_path, capsys, monkeypatch):
    from qcar.optimizer.study import runner

    f = tmp_path / "g.toml"
    f.write_text(GRID)
    full = tmp_path / "full"
    assert main(["study", str(f), "--out", str(full), "--quiet", "--jobs", "1"]) == 0
    real, calls = runner.run_task, []

    def interrupted_at_the_second_batch(task):
        calls.append(task.index)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(task)

    out = tmp_path / "r"
    monkeypatch.setattr(runner, "run_task", interrupted_at_the_second_batch)
    assert main(["study", str(f), "--out", str(out), "--quiet", "--jobs", "1"]) == 130
    assert json.loads((out / "study.json").read_text())["status"] == "interrupted"
    monkeypatch.setattr(runner, "run_task", real)
    capsys.readouterr()
    assert main(["study", str(f), "--out", str(out), "--quiet", "--jobs", "1", "--resume"]) == 0
    assert "1 resumed" in capsys.readouterr().out  # the bookkeeping is on the console
    assert snapshot(out) == snapshot(full)
    counts = json.loads((out / "study.json").read_text())["counts"]
    assert "resumed" not in counts and "run" not in counts and counts["rows"] == 3


def test_ctrl_c_of_a_study_stops_at_the_next_safe_point(tmp_path, capsys, monkeypatch):
    """A SIGINT that native code or an ignoring callback swallowed still stops the
    study before its next batch: nothing more is run."""
    from qcar.optimizer import process
    from qcar.optimizer.study import runner

    f = tmp_path / "g.toml"
    f.write_text(GRID)
    real, calls = runner.run_task, []

    def swallowed(task):
        calls.append(task.index)
        try:
            signal.raise_signal(signal.SIGINT)
        except KeyboardInterrupt:  # as CasADi does with an interrupt inside IPOPT
            pass
        assert process.interrupted()
        return real(task)

    monkeypatch.setattr(runner, "run_task", swallowed)
    assert main(["study", str(f), "--out", str(tmp_path / "r"), "--quiet", "--jobs", "1"]) == 130
    assert calls == [0]
    assert json.loads((tmp_path / "r" / "study.json").read_text())["status"] == "interrupted"
    assert capsys.readouterr().err == "qcar study: interrupted\n"
    assert Path(tmp_path / "r" / "cases.csv").read_text().count("\n") == 2


IN_IPOPT = """
import os, pathlib, sys, time
from qcar.optimizer import progress
from qcar.optimizer.cli import main

real, seen = progress.bar, []

def bar(desc, quiet):
    line, report = real(desc, quiet)

    def watched(it, f, inf):
        seen.append(it)
        report(it, f, inf)
        if it == 2:  # inside IPOPT's iteration callback: the test sends SIGINT now
            pathlib.Path(os.environ["MARK"]).write_text("in ipopt")
            for _ in range(12000):  # bounded: 120 s
                if pathlib.Path(os.environ["SENT"]).exists():
                    break
                time.sleep(0.01)
            for _ in range(10):
                time.sleep(0.01)

    return line, watched

progress.bar = bar
status = main(["optimize", "--duration", "1", "--lead-in", "0.5", "--grid-rate", "50", "--global", "off",
               "--out", os.environ["OUT"]])
print(max(seen))
sys.exit(status)
"""


def test_a_real_ctrl_c_inside_ipopt_stops_it_at_once_and_says_only_interrupted(tmp_path):
    """IPOPT runs with the interrupt deferred (a flag, no exception inside CasADi, which
    would print a warning): its iteration callback must then stop it at once."""
    env = {"OUT": str(tmp_path / "o"), "MARK": str(tmp_path / "mark"), "SENT": str(tmp_path / "sent")}
    p = python(IN_IPOPT, env)
    try:
        t0 = time.time()
        while not (tmp_path / "mark").exists() and p.poll() is None and time.time() - t0 < 300:
            time.sleep(0.01)
        assert (tmp_path / "mark").exists(), p.communicate()[1]
        p.send_signal(signal.SIGINT)
        (tmp_path / "sent").write_text("sent")
        out, err = p.communicate(timeout=300)
    finally:
        p.kill()
    assert p.returncode == 130 and err == "qcar optimize: interrupted\n", err  # no CasADi warning
    assert out.split() == ["2"]  # IPOPT stopped at the iteration the Ctrl-C came in
    assert sorted(x.name for x in tmp_path.iterdir()) == ["mark", "sent"]


def test_native_code_runs_with_the_interrupt_deferred_and_raised_on_the_way_out(monkeypatch):
    """Inside ``process.deferred`` (IPOPT's solves) a SIGINT only sets the flag, as CasADi
    needs (it reports a KeyboardInterrupt raised inside IPOPT as a warning on stderr);
    the flag is raised on the way out, and the CLI calls a failure after a Ctrl-C
    interrupted."""
    from qcar.optimizer import process

    monkeypatch.setitem(process._state, "armed", True)
    previous = signal.signal(signal.SIGINT, process._handler)
    try:
        process.reset()
        reached = []
        try:
            with process.deferred():
                signal.raise_signal(signal.SIGINT)  # as CasADi's PyErr_CheckSignals runs the handler
                reached.append("after the signal")
        except KeyboardInterrupt:
            reached.append("raised on the way out")
        assert reached == ["after the signal", "raised on the way out"]
    finally:
        signal.signal(signal.SIGINT, previous)
        process.reset()


def test_a_failure_that_follows_a_ctrl_c_is_interrupted(tmp_path, capsys, monkeypatch):
    """Native code that turns a Ctrl-C into an error (a failed solve, an exception of its
    own) cannot make the run look failed."""
    from qcar.optimizer import driver
    from qcar.optimizer.errors import SolverFailure

    for error in (SolverFailure("IPOPT failed: NonIpopt_Exception_Thrown"), RuntimeError("casadi")):
        def solve(*a, error=error, **k):
            try:
                signal.raise_signal(signal.SIGINT)
            except KeyboardInterrupt:  # swallowed by the native code, which fails instead
                pass
            raise error

        monkeypatch.setattr(driver, "optimize", solve)
        assert main(["optimize", *QUICK, "--out", str(tmp_path / "o")]) == 130
        assert capsys.readouterr().err == "qcar optimize: interrupted\n"
        assert list(tmp_path.iterdir()) == []


def test_an_error_that_a_ctrl_c_caused_is_not_a_failed_row(tmp_path, capsys, monkeypatch):
    """A case whose native code turned a Ctrl-C into an error is interrupted, not
    recorded as a failed case (which --resume would then never run again)."""
    from qcar.optimizer.study import runner

    f = tmp_path / "g.toml"
    f.write_text(GRID)
    real = runner._metrics_rows

    def broken_by_ctrl_c(model, params, scenario):
        if any(p["b2"] == 1550.0 for p in params):
            try:
                signal.raise_signal(signal.SIGINT)
            except KeyboardInterrupt:  # swallowed by native code, which fails instead
                pass
            raise RuntimeError("native code failed")
        return real(model, params, scenario)

    monkeypatch.setattr(runner, "_metrics_rows", broken_by_ctrl_c)
    out = tmp_path / "r"
    assert main(["study", str(f), "--out", str(out), "--quiet", "--jobs", "1"]) == 130
    assert capsys.readouterr().err == "qcar study: interrupted\n"
    assert "native code failed" not in (out / "cases.csv").read_text()
    assert json.loads((out / "study.json").read_text())["status"] == "interrupted"
