"""Benchmark: the default ``qcar optimize --objective wrms`` end to end, collocation vs shooting.

Run: ``python benchmarks/bench_optimize.py [--runs 3] [--skip-shooting] [-- extra qcar options]``

* Collocation: ``qcar optimize --objective wrms`` as a whole process (Python
  start-up, imports, problem set-up with the nominal simulation, NLP build,
  IPOPT, exact re-simulation, CSVs and plots) on the default problem.
* Shooting: the same command with ``--method shooting`` (SLSQP over the
  exact simulator), in the same run, alternating with the collocation runs.
* The user's alternative: ``benchmarks/user_slsqp_lsim.py``, SLSQP over
  ``scipy.signal.lsim`` written as a user would (``--user-runs`` runs, default
  1; ``--user-runs 0`` skips it); its optimum is re-simulated by qcar.
* Reported: median wall time of ``--runs`` runs of each, their ratio, both
  re-simulated objectives, whether collocation is at least as good within
  0.1 %, and the split of one collocation run from its ``timings.json``
  block (imports are timed separately as a process that only imports).
  Ends with a markdown table for the README.

Uses only public tools: the Python interpreter running this script and the
``qcar`` package installed in it.
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
from pathlib import Path

from common import machine_line, objective_of, run_user_script, timed, timed_cpu

IMPORTS = ("import qcar.optimizer.cli, qcar.optimizer.commands.optimize, qcar.optimizer.driver, "
           "qcar.optimizer.collocation, "
           "qcar.optimizer.shooting, qcar.models.linear, casadi, scipy.optimize, pandas, matplotlib.pyplot")



def run_optimize(method: str, extra: list[str], work: Path, i: int) -> dict:
    out = work / f"{method}-{i}"
    cmd = [sys.executable, "-m", "qcar", "optimize", "--objective", "wrms", "--method", method,
           "--out", str(out), *extra]
    wall, cpu, r = timed_cpu(cmd)
    doc_path = out / "optimum.json"
    if not doc_path.exists():
        raise SystemExit(f"{method} run {i} wrote no optimum.json (exit {r.returncode}): {r.stderr.strip()}")
    doc = json.loads(doc_path.read_text())
    doc["timings"] = json.loads((out / "timings.json").read_text())
    return {"wall": wall, "cpu": cpu, "rc": r.returncode, "doc": doc}




def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3, help="runs of each method (median reported; default 3)")
    ap.add_argument("--skip-shooting", action="store_true", help="time collocation only")
    ap.add_argument("--user-runs", type=int, default=1,
                    help="runs of the user's SLSQP-over-lsim script (default 1; 0 skips it)")
    ap.add_argument("extra", nargs="*", help="extra qcar optimize options (after --)")
    args = ap.parse_args(argv)
    if args.runs < 1:
        ap.error("--runs must be >= 1")
    methods = ["collocation"] + ([] if args.skip_shooting else ["shooting"])
    runs: dict[str, list[dict]] = {m: [] for m in methods}
    imports = []
    with tempfile.TemporaryDirectory(prefix="bench-optimize-") as tmp:
        work = Path(tmp)
        for i in range(args.runs):
            for m in methods:
                res = run_optimize(m, args.extra, work, i)
                runs[m].append(res)
                d = res["doc"]
                print(f"  run {i + 1}/{args.runs} {m:<11s} {res['wall']:7.2f} s (CPU {res['cpu']:.2f} s)  "
                      f"exit {res['rc']}  "
                      f"status {d['status']:<10s} objective {objective_of(d):.6f}  "
                      f"iterations {d['solver']['iterations']}", flush=True)
            t, r = timed([sys.executable, "-c", IMPORTS])
            if r.returncode == 0:
                imports.append(t)
    user = []
    for i in range(args.user_runs):
        user.append(run_user_script())
        u, t = user[-1], user[-1]["wall"]
        print(f"  user run {i + 1}/{args.user_runs} SLSQP+lsim  {t:7.2f} s  iterations {u['iterations']}  "
              f"simulations {u['simulations']}  wrms (qcar re-simulation) {u['qcar_wrms']:.6f}", flush=True)

    med = {m: statistics.median(r["wall"] for r in runs[m]) for m in methods}
    cpu = {m: statistics.median(r["cpu"] for r in runs[m]) for m in methods}
    last = {m: runs[m][-1]["doc"] for m in methods}
    obj = {m: statistics.median(objective_of(r["doc"]) for r in runs[m]) for m in methods}
    nominal = last["collocation"]["objective"]["nominal"]
    print()
    print(machine_line())
    print(f"problem: qcar optimize --objective wrms {' '.join(args.extra)} (scenario "
          f"{json.dumps(last['collocation']['scenario'])}, {last['collocation']['solver']['nlp_variables']} "
          f"NLP variables)")
    print(f"runs per method: {args.runs} (median wall time of the whole process)")
    s = last["collocation"]["solver"]
    imp = statistics.median(imports) if imports else float("nan")
    tm = last["collocation"]["timings"]
    build, solve, drv = tm.get("build_s", float("nan")), tm.get("solve_s", float("nan")), tm["wall_s"]
    proc = runs["collocation"][-1]["wall"]
    print("\nsplit of the last collocation run (from its timings.json):")
    rows = [("imports (python -c 'import ...', median)", imp),
            ("NLP build (transcription, nominal trajectory)", build),
            (f"IPOPT solve ({s['iterations']} iterations)", solve),
            ("re-simulation and verification", drv - build - solve),
            ("rest: problem set-up, nominal simulation, CSVs, plots", proc - imp - drv),
            ("whole process", proc)]
    for label, v in rows:
        print(f"  {label:<55s} {v:7.2f} s")
    print("\n| method | median wall (s) | median CPU (s) | iterations | wrms nominal | "
          "wrms optimal (re-simulated) | status |")
    print("|---|---|---|---|---|---|---|")
    for m in methods:
        d = last[m]
        print(f"| {m} | {med[m]:.2f} | {cpu[m]:.2f} | {d['solver']['iterations']} | {nominal:.5f} | "
              f"{obj[m]:.5f} "
              f"({100 * (obj[m] / nominal - 1):+.2f} %) | {d['status']} |")
    if user:
        uw = statistics.median(u["wall"] for u in user)
        uc = statistics.median(u["cpu"] for u in user)
        uo = statistics.median(u["qcar_wrms"] for u in user)
        u = user[-1]
        print(f"| user: SLSQP over scipy.signal.lsim | {uw:.2f} | {uc:.2f} | {u['iterations']} "
              f"({u['simulations']} simulations) | {nominal:.5f} | "
              f"{uo:.5f} ({100 * (uo / nominal - 1):+.2f} %) | "
              f"{'converged' if u['success'] else 'not converged'}, limits "
              f"{'held' if u['qcar_limits_ok'] else 'violated'} on qcar's re-simulation |")
        for m in methods:
            print(f"{m}: {uw / med[m]:.1f}x faster (wall; CPU {uc / cpu[m]:.1f}x) than the user's script, "
                  "objective "
                  f"{100 * (obj[m] / uo - 1):+.3f} % against it")
    if "shooting" in methods:
        ratio = med["shooting"] / med["collocation"]
        print(f"CPU time: collocation {cpu['collocation']:.2f} s, shooting {cpu['shooting']:.2f} s "
              f"(shooting / collocation {cpu['shooting'] / cpu['collocation']:.2f}x)")
        as_good = obj["collocation"] <= obj["shooting"] * 1.001
        print(f"\nspeed-up (shooting / collocation wall time): {ratio:.2f}x; collocation objective "
              f"{'is' if as_good else 'is NOT'} at least as good as shooting's within 0.1 % "
              f"({100 * (obj['collocation'] / obj['shooting'] - 1):+.3f} %)")
        goal = med["collocation"] <= 1.0 and ratio >= 4.0 and as_good
        print(f"goal (<= 1 s, >= 4x, objective within 0.1 %): {'met' if goal else 'not met'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
