"""Benchmark of issue 9 in one run: start-up of each command, the default optimize by
both methods against the user's SLSQP-over-lsim script, and the default 15-point front.

Run: ``python benchmarks/bench_speed.py [--runs 3] [--pareto-runs 1] [--user-runs 1]
[--baseline-python PATH]``

Every row is a whole ``qcar`` process, timed by wall clock and by CPU time
(user + system of the process and its children: on a shared machine the wall
time measures the queue too). The rows are interleaved run by run, so a change
in machine load hits every row alike; each figure is the median of its runs.

* ``python -c pass`` and ``python -c "import numpy"``: the floor.
* ``qcar --help``, ``qcar simulate --help``: the parser only.
* ``qcar simulate``: the default scenario (simulation, metrics, CSV, 7 plots).
* ``qcar optimize --method shooting`` and ``qcar optimize`` (collocation): the
  default problem end to end (global phase, solve, back-off, verification,
  CSVs, plots, report); the re-simulated objective of each is printed.
* ``qcar pareto --tradeoff susp_defl``: the default 15-point front
  (``--pareto-runs``, 0 skips it), and its ratio to one ``qcar optimize``.
* ``benchmarks/user_slsqp_lsim.py`` (``--user-runs``, 0 skips it): the user's
  alternative; qcar's speed-up and objective against it.

With ``--baseline-python`` (an interpreter whose environment holds another
qcar, e.g. an earlier commit installed with ``pip install -e``), every qcar row
is also run by it, interleaved, and the table gets the baseline's CPU time and
the speed-up. Ends with a markdown table for the README.
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
from pathlib import Path

from common import machine_line, objective_of, run_user_script, timed_cpu

BASE = " (baseline)"
#: Goals of issue 9 (wall seconds on the quiet 2-core machine).
GOALS = {"qcar --help": 0.3, "qcar simulate": 0.8, "qcar optimize --method shooting": 1.0,
         "qcar optimize": 2.5}


def command_lines(python: str, work: Path, tag: str, i: int, pareto: bool) -> dict[str, list[str]]:
    """The command lines of run ``i`` by label (each writes into its own folder)."""
    q = [python, "-m", "qcar"]
    out = {"python -c pass": [python, "-c", "pass"],
           "python -c 'import numpy'": [python, "-c", "import numpy"],
           "qcar --help": q + ["--help"],
           "qcar simulate --help": q + ["simulate", "--help"],
           "qcar simulate": q + ["simulate", "--out", str(work / f"sim{tag}-{i}")],
           "qcar optimize --method shooting": q + ["optimize", "--method", "shooting", "--quiet",
                                                   "--out", str(work / f"sh{tag}-{i}")],
           "qcar optimize": q + ["optimize", "--quiet", "--out", str(work / f"co{tag}-{i}")]}
    if pareto:
        out["qcar pareto --tradeoff susp_defl"] = q + ["pareto", "--tradeoff", "susp_defl", "--quiet",
                                                       "--out", str(work / f"pa{tag}-{i}")]
    return out


def result_of(cmd: list[str]) -> str:
    """What the run found: the re-simulated objective, or the front's verified points."""
    out = Path(cmd[-1])
    if (out / "optimum.json").is_file():
        doc = json.loads((out / "optimum.json").read_text())
        return f"{doc['status']}, a_w {objective_of(doc):.5f} m/s²"
    if (out / "pareto.json").is_file():
        doc = json.loads((out / "pareto.json").read_text())
        return f"{doc['status']}, {doc['counts']['optimal']} of {doc['points']} points verified"
    return ""


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3, help="runs of each command (median; default 3)")
    ap.add_argument("--pareto-runs", type=int, default=1, help="runs of the front (default 1; 0 skips)")
    ap.add_argument("--user-runs", type=int, default=1,
                    help="runs of the user's SLSQP-over-lsim script (default 1; 0 skips)")
    ap.add_argument("--baseline-python", metavar="PATH", default=None,
                    help="an interpreter whose qcar is the baseline, timed in the same run")
    args = ap.parse_args(argv)
    if args.runs < 1 or args.pareto_runs < 0 or args.user_runs < 0:
        ap.error("--runs must be >= 1, --pareto-runs and --user-runs >= 0")
    pythons = [("", sys.executable)] + ([("b", args.baseline_python)] if args.baseline_python else [])
    walls: dict[str, list[float]] = {}
    cpus: dict[str, list[float]] = {}
    found: dict[str, str] = {}
    with tempfile.TemporaryDirectory(prefix="bench-speed-") as tmp:
        work = Path(tmp)
        for i in range(args.runs):
            for tag, python in pythons:
                for label, cmd in command_lines(python, work, tag, i, i < args.pareto_runs).items():
                    if tag and not label.startswith("qcar"):
                        continue
                    key = label + (BASE if tag else "")
                    wall, cpu, r = timed_cpu(cmd)
                    # exit 1 is an honest "not optimal" (an optimize or a partial front): timed
                    if r.returncode not in (0, 1) or (r.returncode == 1 and not result_of(cmd)):
                        raise SystemExit(f"{key} failed (exit {r.returncode}): {r.stderr.strip()[-500:]}")
                    walls.setdefault(key, []).append(wall)
                    cpus.setdefault(key, []).append(cpu)
                    found[key] = result_of(cmd)
                    print(f"  run {i + 1}/{args.runs} {key:<45s} {wall:7.2f} s (CPU {cpu:6.2f} s) "
                          f"{found[key]}", flush=True)
    user = []
    for i in range(args.user_runs):
        user.append(run_user_script())
        wall, cpu = user[-1]["wall"], user[-1]["cpu"]
        print(f"  user run {i + 1}/{args.user_runs} {wall:7.2f} s (CPU {cpu:.2f} s), a_w on qcar's "
              f"re-simulation {user[-1]['qcar_wrms']:.5f}", flush=True)
    med = {k: statistics.median(v) for k, v in walls.items()}
    cpu = {k: statistics.median(v) for k, v in cpus.items()}
    print()
    print(machine_line())
    print(f"runs: {args.runs} (pareto {min(args.pareto_runs, args.runs)}, user script {args.user_runs}); "
          "medians")
    print()
    head = "| command | median wall (s) | median CPU (s) |"
    if args.baseline_python:
        head += " baseline CPU (s) | CPU speed-up |"
    head += " goal (wall s) | result |"
    print(head)
    print("|---" * (head.count("|") - 1) + "|")
    for label in walls:
        if label.endswith(BASE):
            continue
        row = f"| `{label}` | {med[label]:.2f} | {cpu[label]:.2f} |"
        if args.baseline_python:
            b = cpu.get(label + BASE)
            row += " |  |" if b is None else f" {b:.2f} | {b / cpu[label]:.2f}x |"
        goal = GOALS.get(label)
        row += f" {'' if goal is None else f'{goal:g}'} | {found.get(label, '')} |"
        print(row)
    one = "qcar optimize"
    front = "qcar pareto --tradeoff susp_defl"
    if front in med:
        print(f"\nfront / one optimize: wall {med[front] / med[one]:.1f}x, CPU {cpu[front] / cpu[one]:.1f}x "
              "(goal <= 3x)")
    if user:
        uw = statistics.median(u["wall"] for u in user)
        uc = statistics.median(u["cpu"] for u in user)
        uo = statistics.median(u["qcar_wrms"] for u in user)
        print(f"user's SLSQP over scipy.signal.lsim: {uw:.1f} s wall, {uc:.1f} s CPU, a_w {uo:.5f} "
              f"(qcar's re-simulation), {user[-1]['iterations']} iterations, "
              f"{user[-1]['simulations']} simulations")
        for m in ("qcar optimize --method shooting", one):
            print(f"  {m}: {uc / cpu[m]:.0f}x less CPU, {uw / med[m]:.0f}x less wall than the user's script")
    return 0


if __name__ == "__main__":
    sys.exit(main())
