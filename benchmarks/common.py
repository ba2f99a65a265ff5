"""Helpers shared by the benchmark scripts (timing a whole process, naming the machine)."""
from __future__ import annotations

import os
import platform
import resource
import subprocess
import time
from pathlib import Path


def timed(cmd: list[str], **kw) -> tuple[float, subprocess.CompletedProcess]:
    """Wall time (s) of running ``cmd`` to completion, and its result (``kw``: ``env``, ...)."""
    t0 = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True, **kw)
    return time.perf_counter() - t0, r


def timed_cpu(cmd: list[str], **kw) -> tuple[float, float, subprocess.CompletedProcess]:
    """Wall time (s), CPU time (user + system, s, the process and its children) and result.

    On a loaded machine the wall time measures the queue as much as the
    program; the CPU time is what the program itself needed.
    """
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    wall, r = timed(cmd, **kw)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, r


def run_user_script() -> dict:
    """One run of ``user_slsqp_lsim.py`` (the user's SLSQP over scipy.signal.lsim) as a
    process: its JSON line plus ``wall`` and ``cpu`` (s)."""
    import json
    import sys

    wall, cpu, r = timed_cpu([sys.executable, str(Path(__file__).with_name("user_slsqp_lsim.py"))])
    if r.returncode != 0:
        raise SystemExit(f"the user script failed: {r.stderr.strip()}")
    return {"wall": wall, "cpu": cpu, **json.loads(r.stdout.strip().splitlines()[-1])}


def cpu_name() -> str:
    """The CPU model name from /proc/cpuinfo (or what platform knows)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine_line() -> str:
    """One line naming the machine, Python and the load at the time of the call."""
    return (f"machine: {cpu_name()}, {os.cpu_count()} logical CPUs, {platform.system()} "
            f"{platform.release()}, Python {platform.python_version()}; load average at end "
            f"{os.getloadavg()[0]:.2f}")


def objective_of(doc: dict) -> float:
    """Re-simulated objective of an ``optimum.json``; for a non-optimal run, the solver's last point."""
    v = doc["objective"]["optimal"]
    return v if v is not None else (doc.get("last_iterate") or {}).get("objective", float("nan"))
