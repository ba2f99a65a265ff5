"""Benchmark: start-up of every ``qcar`` command, ``--help`` included, as whole processes.

Run: ``python benchmarks/bench_startup.py [--runs 5] [--baseline-python PATH]``

With ``--baseline-python``, every ``qcar`` command line is also timed with
that interpreter (an environment holding another qcar, e.g. an earlier
commit installed with ``pip install -e``), interleaved with this one's, and
the table gets the baseline's CPU time and the speed-up.

Each row is the median wall time of ``--runs`` runs of one command line,
interleaved so that a change in machine load hits every row alike:

* ``python -c pass`` (the interpreter alone) and ``python -c "import numpy"``
  are the baselines measured in the same run;
* ``qcar --help`` and ``qcar COMMAND --help`` for every command (the parser
  only: no numerical library beyond numpy may load);
* ``qcar simulate`` on the default scenario (simulation, metrics, CSV, four
  plots) and ``qcar comfort`` on its ``timeseries.csv``.

Ends with a markdown table: median wall and CPU time (user + system; on a
loaded machine the wall time measures the queue too), the ratio of CPU times
to the interpreter alone, and the goal.
Uses only the interpreter running this script and the ``qcar`` installed in it.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
from pathlib import Path

from common import machine_line, timed, timed_cpu

QCAR = [sys.executable, "-m", "qcar"]
BASE = " (baseline)"
COMMANDS = ("simulate", "comfort", "optimize", "pareto", "study")
GOALS = {"qcar --help": 0.3, "qcar simulate": 0.8}


def cases(work: Path) -> dict[str, list[str]]:
    """The command lines to time, by label."""
    out = {"python -c pass": [sys.executable, "-c", "pass"],
           "python -c 'import numpy'": [sys.executable, "-c", "import numpy"],
           "qcar --help": QCAR + ["--help"]}
    for c in COMMANDS:
        out[f"qcar {c} --help"] = QCAR + [c, "--help"]
    out["qcar simulate"] = QCAR + ["simulate", "--out", str(work / "sim")]
    out["qcar comfort timeseries.csv"] = QCAR + ["comfort", str(work / "ref" / "timeseries.csv"),
                                                 "--column", "seat_acc"]
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5, help="runs of each command (median; default 5)")
    ap.add_argument("--baseline-python", metavar="PATH", default=None,
                    help="an interpreter whose qcar is the baseline, timed in the same run")
    args = ap.parse_args(argv)
    if args.runs < 1:
        ap.error("--runs must be >= 1")
    with tempfile.TemporaryDirectory(prefix="bench-startup-") as tmp:
        work = Path(tmp)
        _, r = timed(QCAR + ["simulate", "--out", str(work / "ref")])
        if r.returncode != 0:
            raise SystemExit(f"qcar simulate failed: {r.stderr.strip()}")
        todo = cases(work)
        if args.baseline_python:
            for label, cmd in list(todo.items()):
                if label.startswith("qcar"):
                    todo[label + BASE] = [args.baseline_python] + cmd[1:]
        walls: dict[str, list[float]] = {k: [] for k in todo}
        cpus: dict[str, list[float]] = {k: [] for k in todo}
        for i in range(args.runs):
            for label, cmd in todo.items():
                if label.startswith("qcar simulate") and "--help" not in label:
                    tag = "b" if BASE in label else ""
                    cmd = cmd[:-1] + [str(work / f"sim-{i}-{len(walls[label])}{tag}")]
                t, c, r = timed_cpu(cmd)
                if r.returncode != 0:
                    raise SystemExit(f"{label} failed (exit {r.returncode}): {r.stderr.strip()}")
                walls[label].append(t)
                cpus[label].append(c)
            print(f"  run {i + 1}/{args.runs} done", flush=True)
    med = {k: statistics.median(v) for k, v in walls.items()}
    cpu = {k: statistics.median(v) for k, v in cpus.items()}
    base = cpu["python -c pass"]
    print()
    print(machine_line())
    print()
    head = "| command | median wall (s) | median CPU (s) | CPU x interpreter alone |"
    if args.baseline_python:
        head += " baseline CPU (s) | CPU speed-up |"
    print(head + " goal (s) | met (CPU)? |")
    print("|---" * (head.count("|") + 1) + "|")
    for label, m in med.items():
        if label.endswith(BASE):
            continue
        goal = GOALS.get(label)
        met = "" if goal is None else ("yes" if cpu[label] <= goal else "no")
        row = f"| `{label}` | {m:.3f} | {cpu[label]:.3f} | {cpu[label] / base:.1f} |"
        if args.baseline_python:
            b = cpu.get(label + BASE)
            row += " |  |" if b is None else f" {b:.3f} | {b / cpu[label]:.1f}x |"
        print(row + f" {'' if goal is None else f'{goal:g}'} | {met} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
