"""The figure worker obeys the reliability rules.

A command run as its own process draws its figures in a worker process
(optimizer.outputs.figureworker): an interrupt while the worker draws commits
nothing and leaves no worker behind; the worker dies with its parent; a figure
that fails, or a worker that ends, is a failure (exit 1, nothing committed), never
a silent success; and the worker's files are the bytes an in-process run draws.
"""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from conftest import qcar
from test_safety import QUICK, snapshot

#: A command line run as its own process (sys.argv, so the worker is used), with the
#: worker's jobs changed by JOB: "sleep" (a long first job: the worker is busy drawing),
#: "raise" (a job that fails), "exit" (the worker ends). The parent writes the worker's
#: pid to MARK when it starts waiting for the figures.
SCRIPT = """
import operator, os, pathlib, sys, time
from qcar.optimizer.outputs import figureworker as fw

real_submit, real_wait = fw.Worker.submit, fw.Worker.wait
job = os.environ["JOB"]

def submit(self, fn, *a, **k):
    if job == "sleep":
        real_submit(self, time.sleep, 120)
    elif job == "raise":
        real_submit(self, operator.truediv, 1, 0)
    elif job == "exit":
        real_submit(self, os._exit, 3)
    real_submit(self, fn, *a, **k)

def wait(self):
    pathlib.Path(os.environ["MARK"]).write_text(str(self.pid))
    real_wait(self)

fw.Worker.submit, fw.Worker.wait = submit, wait
from qcar.optimizer.cli import main
sys.argv = ["qcar", *os.environ["ARGS"].split()]
sys.exit(main())
"""


def start(tmp_path: Path, job: str, args: str):
    env = {**os.environ, "JOB": job, "MARK": str(tmp_path / "mark"), "ARGS": args}
    # a session of its own: the test signals its process group, as a terminal's Ctrl-C does
    return subprocess.Popen([sys.executable, "-c", SCRIPT], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=env, start_new_session=True)


def marked_pid(tmp_path: Path, p) -> int:
    t0 = time.time()
    while not (tmp_path / "mark").exists() and p.poll() is None and time.time() - t0 < 180:
        time.sleep(0.01)
    assert (tmp_path / "mark").exists(), p.communicate()[1]
    time.sleep(0.05)
    return int((tmp_path / "mark").read_text())


def alive(pid: int) -> bool:
    """True while ``pid`` runs (a zombie that nobody reaped has ended)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state not in ("Z", "X")


def gone_within(pid: int, seconds: float) -> bool:
    t0 = time.time()
    while alive(pid) and time.time() - t0 < seconds:
        time.sleep(0.02)
    return not alive(pid)


def test_ctrl_c_while_the_worker_draws_commits_nothing_and_ends_it(tmp_path):
    for command in ("simulate", "optimize --statistic stationary --quiet"):
        out = tmp_path / command.split()[0]
        (tmp_path / "mark").unlink(missing_ok=True)
        p = start(tmp_path, "sleep", f"{command} {' '.join(QUICK)} --out {out}")
        try:
            worker = marked_pid(tmp_path, p)
            assert alive(worker)
            os.killpg(p.pid, signal.SIGINT)  # Ctrl-C at the terminal: the whole foreground group
            _, err = p.communicate(timeout=60)
        finally:
            p.kill()
        assert p.returncode == 130, err
        assert err.strip().splitlines()[-1] == f"qcar {command.split()[0]}: interrupted", err
        assert "Traceback" not in err
        assert not out.exists()
        assert [q.name for q in tmp_path.iterdir() if q.name != "mark"] == []  # no staging folder left
        assert gone_within(worker, 10), "the figure worker outlived the interrupted run"


def test_the_worker_dies_with_its_parent(tmp_path):
    p = start(tmp_path, "sleep", f"simulate {' '.join(QUICK)} --out {tmp_path / 'o'}")
    try:
        worker = marked_pid(tmp_path, p)
        assert alive(worker)
        os.kill(p.pid, signal.SIGKILL)  # no handler, no finally: only the kernel can end the worker
        p.wait(timeout=30)
        assert gone_within(worker, 10), "the figure worker outlived its killed parent"
    finally:
        p.kill()
        p.communicate()


def test_a_figure_that_fails_is_a_failure_not_a_silent_success(tmp_path):
    for job, needle in (("raise", "truediv: ZeroDivisionError: division by zero"),
                        ("exit", "(exit 3)")):  # the worker ends: said at the next submit or at the wait
        out = tmp_path / job
        (tmp_path / "mark").unlink(missing_ok=True)
        p = start(tmp_path, job, f"simulate {' '.join(QUICK)} --out {out}")
        _, err = p.communicate(timeout=180)
        assert p.returncode == 1, err
        (line,) = err.strip().splitlines()
        assert line.startswith("qcar simulate: internal error: FigureFailure: ") and needle in line, err
        assert line.endswith("(set QCAR_DEBUG=1 for a traceback)")
        assert not out.exists()


def test_the_workers_figures_are_the_in_process_bytes(tmp_path, cli):
    """Drawn in the worker (a process of its own) or in-process (cli.main(argv)): the same files."""
    for command in (["simulate"], ["optimize", "--statistic", "stationary", "--quiet"]):
        a, b = tmp_path / f"{command[0]}-worker", tmp_path / f"{command[0]}-inline"
        r = qcar(*command, *QUICK, "--out", a)
        assert r.returncode == 0, r.stderr
        code, _, err = cli(*command, *QUICK, "--out", b)
        assert code == 0, err
        sa, sb = snapshot(a), snapshot(b)
        assert sorted(sa) == sorted(sb) and any(n.endswith(".png") for n in sa)
        timed = {"timings.json"}  # wall times differ run to run
        same = {n for n in sa if n not in timed and (sa[n] == sb[n] or n.endswith((".html", ".md"))
                                                    and _untimed(sa[n]) == _untimed(sb[n]))}
        assert same == set(sa) - timed, sorted(set(sa) - timed - same)


def _untimed(text: bytes) -> bytes:
    """A report without its lines of timings."""
    return b"\n".join(ln for ln in text.splitlines() if b" s" not in ln and b"version" not in ln)
