"""Benchmark: IPOPT's initial barrier parameter for the started collocation solve.

Run: ``python benchmarks/bench_started.py [--mu 1e-4 1e-5]``

The default ``qcar optimize`` starts IPOPT from the global phase's candidate
with :data:`optimizer.collocation.STARTED_OPTIONS` (a small ``mu_init`` and
bound push keep it near the start). For each of five problems (the default,
the VDV objective, class D at 60 km/h, class B at 90 km/h with seed 3, and 20
km/h) this script runs the global phase once, then the started solve with
each ``--mu`` value (the rest of the options as shipped) on a fresh
:class:`optimizer.collocation.Transcription`, exactly as the driver does
(calibrated limits, the candidate's trajectory as the start). Reported:
iterations, wall time, IPOPT's status, and the collocation and re-simulated
objectives, which must agree between the values within 0.01 %.
"""
from __future__ import annotations

import argparse
import sys
import time

from common import machine_line


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mu", type=float, nargs="+", default=[1e-4, 1e-5], help="mu_init values")
    args = ap.parse_args(argv)
    from qcar.models.scenario import Scenario
    from qcar.optimizer import collocation as co
    from qcar.optimizer import globalsearch
    from qcar.optimizer.driver import calibrated_limits
    from qcar.optimizer.problem import resolve
    from qcar.optimizer.spec import ProblemSpec

    cases = {"default (wrms, class C, 40 km/h)": {}, "vdv objective": {"objective": "vdv"},
             "class D, 60 km/h": {"scenario": Scenario(road="iso8608:D", speed_kmh=60.0)},
             "class B, 90 km/h, seed 3": {"scenario": Scenario(road="iso8608:B", speed_kmh=90.0, seed=3)},
             "class C, 20 km/h": {"scenario": Scenario(speed_kmh=20.0)}}
    shipped = dict(co.SOLVER_KINDS["started"])
    rows = []
    try:
        for name, kw in cases.items():
            prob = resolve(ProblemSpec(**kw))
            gs = globalsearch.search(prob)
            for mu in args.mu:
                co.SOLVER_KINDS["started"] = {**shipped, "ipopt.mu_init": mu}
                tr = co.Transcription(prob, first="started")
                w = tr.guess(gs.best.solution.values)
                nlp0 = calibrated_limits(prob.limits, tr.measure(w), gs.best.solution.measures)
                t0 = time.perf_counter()
                sol = tr.solve(nlp0, start=w)
                wall = time.perf_counter() - t0
                resim = prob.objective_value(prob.evaluate(sol.values))
                rows.append((name, mu, sol.iterations, wall, sol.status, sol.objective, resim))
                print(f"  {name:<34s} mu_init {mu:g}: {sol.iterations:3d} iterations {wall:6.2f} s "
                      f"{sol.status}, objective {sol.objective:.7f} (re-simulated {resim:.7f})", flush=True)
    finally:
        co.SOLVER_KINDS["started"] = shipped
    print()
    print(machine_line())
    print("\n| problem | mu_init | iterations | wall (s) | status | objective (collocation) | re-simulated |")
    print("|---|---|---|---|---|---|---|")
    for name, mu, it, wall, status, obj, resim in rows:
        print(f"| {name} | {mu:g} | {it} | {wall:.2f} | {status} | {obj:.7f} | {resim:.7f} |")
    worst = 0.0
    for name in cases:
        vals = [r[6] for r in rows if r[0] == name]
        worst = max(worst, (max(vals) - min(vals)) / min(vals))
    print(f"\nlargest relative difference of the re-simulated objectives between the values: {worst:.1e}"
          + (" (over 0.01 %: not the same optimum)" if worst > 1e-4 else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
