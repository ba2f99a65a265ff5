"""Benchmark: the stationary (Lyapunov) optimize, alone and over nine load cases.

Run: ``python benchmarks/bench_robust.py [--runs 5] [--solves 21]``

* **Solve**: the default stationary problem (4 parameters, class C, 40 km/h,
  3-sigma limits at nominal), its NLP built once in this process and solved
  ``--solves`` times from the nominal design; median wall and CPU time of one
  IPOPT solve. Goal <= 20 ms.
* **Whole process**: ``qcar optimize --statistic stationary`` as a process
  (start-up, imports, problem set-up, NLP build and solve, numpy Lyapunov,
  the 90 s check simulation, CSVs and plots), median of ``--runs``; beside it,
  in the same run, a process that only imports what the command imports.
  Goal <= 1 s.
* **Nine load cases**: driver mass 55/80/110 kg x 30/50/80 km/h, worst case
  (``aggregate = "max"``, as studies/robust_payload_speed.toml), against the
  one-scenario solve measured in the same run: ratio of the median solve
  times and of the whole processes. Goal <= 10x.

* **Three record load cases** (``--record``): ``qcar optimize --config`` with
  three ``[[scenarios]]`` (30, 40 and 60 km/h, the default 4 s class C record,
  seeds 1-3) against the default one-scenario ``qcar optimize`` in the same
  run, whole processes. Goal <= 4x.
Ends with a markdown table for the README. Load average is printed: on a
shared machine compare ratios, not absolute times.
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

from common import machine_line, timed

IMPORTS = ("import qcar.optimizer.cli, qcar.optimizer.commands.optimize, qcar.optimizer.driver, "
           "qcar.optimizer.lyapunov, qcar.models.linear, casadi, matplotlib.pyplot")

NINE = [{"speed_kmh": v, "parameters": {"mp": m}} for m in (55, 80, 110) for v in (30, 50, 80)]


def config_text() -> str:
    """An optimize --config file with the nine load cases, worst case."""
    lines = ['statistic = "stationary"', 'aggregate = "max"']
    for case in NINE:
        lines += ["[[scenarios]]", f"speed_kmh = {case['speed_kmh']}",
                  f"parameters = {{ mp = {case['parameters']['mp']} }}"]
    return "\n".join(lines) + "\n"


def solve_times(scenarios, solves: int) -> dict:
    """Median wall and CPU time (s) of one solve of a built stationary NLP."""
    from qcar.optimizer.driver import optimize
    from qcar.optimizer.lyapunov import Case, LyapunovNLP
    from qcar.optimizer.problem import resolve
    from qcar.optimizer.spec import ProblemSpec
    from qcar.optimizer.statistic import stationary_road

    prob = resolve(ProblemSpec(statistic="stationary", scenarios=scenarios, aggregate="max"))
    cases = None
    if prob.cases:
        cases = [Case(lc.name, dict(lc.problem.base), stationary_road(lc.problem.scenario).road_class,
                      lc.problem.scenario.speed, lc.weight, dict(lc.problem.limits)) for lc in prob.cases]
    t0 = time.perf_counter()
    nlp = LyapunovNLP(prob, cases, "max" if cases else "mean")
    build = time.perf_counter() - t0
    walls, cpus, iters = [], [], []
    for _ in range(solves):
        c0, w0 = time.process_time(), time.perf_counter()
        sol = nlp.solve(prob.limits)
        walls.append(time.perf_counter() - w0)
        cpus.append(time.process_time() - c0)
        iters.append(sol.iterations)
        if not sol.success:
            raise SystemExit(f"solve failed: {sol.status}")
    res = optimize(prob)
    return {"wall": statistics.median(walls), "cpu": statistics.median(cpus), "build": build,
            "iterations": iters[0], "variables": nlp.nlp_variables, "status": res.status,
            "objective": res.objective_resim}


def optimize_process(out: Path, args: list[str], what: str) -> tuple[float, dict]:
    """Wall time and optimum.json of one whole ``qcar optimize`` process; a failed run stops the benchmark."""
    wall, r = timed([sys.executable, "-m", "qcar", "optimize", "--out", str(out), *args])
    if r.returncode != 0:
        raise SystemExit(f"{what} failed (exit {r.returncode}): {r.stderr.strip()}")
    return wall, json.loads((out / "optimum.json").read_text())


def process_times(cmd_extra: list[str], runs: int, work: Path, tag: str) -> tuple[float, dict]:
    walls, doc = [], {}
    for i in range(runs):
        wall, doc = optimize_process(work / f"{tag}-{i}", ["--statistic", "stationary", *cmd_extra],
                                     f"{tag} run {i}")
        walls.append(wall)
    return statistics.median(walls), doc


RECORD_CONFIG = ("aggregate = \"max\"\n"
                 "[[scenarios]]\nspeed_kmh = 30\nseed = 1\n"
                 "[[scenarios]]\nspeed_kmh = 40\nseed = 2\n"
                 "[[scenarios]]\nspeed_kmh = 60\nseed = 3\n")


def record_times(runs: int, work: Path) -> tuple[float, float, dict, dict]:
    """Median whole-process times of the default record optimize and of three record load cases."""
    cfg = work / "record3.toml"
    cfg.write_text(RECORD_CONFIG)
    one, three, docs = [], [], {}
    for i in range(runs):
        for tag, extra, acc in (("rec1", [], one), ("rec3", ["--config", str(cfg)], three)):
            wall, docs[tag] = optimize_process(work / f"{tag}-{i}", ["--validate", "0", *extra],
                                               f"{tag} run {i}")
            acc.append(wall)
    return statistics.median(one), statistics.median(three), docs["rec1"], docs["rec3"]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5, help="whole-process runs of each (median; default 5)")
    ap.add_argument("--solves", type=int, default=21, help="in-process solves of each NLP (median)")
    ap.add_argument("--record", action="store_true",
                    help="also time three record load cases against one (slow: collocation)")
    args = ap.parse_args(argv)
    if args.runs < 1 or args.solves < 1:
        ap.error("--runs and --solves must be >= 1")
    one = solve_times(None, args.solves)
    nine = solve_times(NINE, args.solves)
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        cfg = work / "nine.toml"
        cfg.write_text(config_text())
        imp = statistics.median(timed([sys.executable, "-c", IMPORTS])[0] for _ in range(args.runs))
        p_one, doc_one = process_times([], args.runs, work, "one")
        p_nine, doc_nine = process_times(["--config", str(cfg)], args.runs, work, "nine")
        rec = record_times(args.runs, work) if args.record else None
    r_solve = nine["wall"] / one["wall"]
    r_proc = p_nine / p_one
    print(f"one scenario: {one['variables']} variables, {one['iterations']} iterations, solve "
          f"{1e3 * one['wall']:.1f} ms wall / {1e3 * one['cpu']:.1f} ms CPU (median of {args.solves}), "
          f"NLP build {1e3 * one['build']:.0f} ms, a_w {one['objective']:.5f} ({one['status']})")
    print(f"nine load cases: {nine['variables']} variables, {nine['iterations']} iterations, solve "
          f"{1e3 * nine['wall']:.1f} ms wall / {1e3 * nine['cpu']:.1f} ms CPU, build "
          f"{1e3 * nine['build']:.0f} ms, worst-case a_w {nine['objective']:.5f} ({nine['status']})")
    print(f"whole process (median of {args.runs}): one {p_one:.2f} s (in-process solver wall "
          f"{doc_one['solver']['wall_s']:.2f} s), nine {p_nine:.2f} s; imports alone {imp:.2f} s")
    if rec:
        print(f"record (median of {args.runs}): one scenario {rec[0]:.2f} s "
              f"({rec[2]['solver']['iterations']} iterations), three load cases {rec[1]:.2f} s "
              f"({rec[3]['solver']['iterations']} iterations, {rec[3]['solver']['nlp_variables']} "
              f"variables, status {rec[3]['status']})")
    print(machine_line())
    print()
    print("| benchmark | qcar | baseline (same run) | ratio | goal | met? |")
    print("|---|---|---|---|---|---|")
    print(f"| stationary default optimize, one IPOPT solve | {1e3 * one['wall']:.1f} ms wall, "
          f"{1e3 * one['cpu']:.1f} ms CPU, {one['iterations']} iterations | - | - | <= 20 ms | "
          f"{'yes' if one['wall'] <= 0.02 else 'no'} |")
    print(f"| `qcar optimize --statistic stationary`, whole process | {p_one:.2f} s | imports alone "
          f"{imp:.2f} s | - | <= 1 s | {'yes' if p_one <= 1.0 else 'no'} |")
    print(f"| nine load cases, worst case, one solve | {1e3 * nine['wall']:.1f} ms | one scenario "
          f"{1e3 * one['wall']:.1f} ms | {r_solve:.1f}x | <= 10x | {'yes' if r_solve <= 10 else 'no'} |")
    print(f"| nine load cases, whole process | {p_nine:.2f} s | one scenario {p_one:.2f} s | "
          f"{r_proc:.1f}x | <= 10x | {'yes' if r_proc <= 10 else 'no'} |")
    if rec:
        r_rec = rec[1] / rec[0]
        print(f"| three record load cases, whole process | {rec[1]:.1f} s | one scenario {rec[0]:.1f} s | "
              f"{r_rec:.1f}x | <= 4x | {'yes' if r_rec <= 4 else 'no'} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
