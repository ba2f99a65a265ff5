"""Benchmark: the collocation NLP of a dual-rate car against the linear car's, on the default scenario.

Run: ``python benchmarks/bench_nonlinear_nlp.py [--runs 3] [--smoothing 0.01]``

For the linear car (design b1, b2, k1, k2) and the dual-rate car (b1, b2, b2_rebound, k1, k2,
switches smoothed, :data:`optimizer.solvers.collocation.SMOOTHING` of each switch's scale), in
one run, alternating: the NLP's build (:class:`Transcription`, the start-state fit included) and
one cold solve from the nominal design under the nominal limits. Reported: medians of the build
and solve wall and CPU times, IPOPT iterations, their ratios (dual-rate / linear), and the
accuracy of the dual-rate collocation against the exact nonlinear simulator at its optimum and
at a fixed design with ``b2_rebound = 2 b2``.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time

from common import machine_line


def _cpu() -> float:
    return time.process_time()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3, help="builds and solves of each car")
    ap.add_argument("--smoothing", type=float, default=None, help="width fraction (default: shipped)")
    args = ap.parse_args(argv)
    from qcar.optimizer.formulation.problem import resolve
    from qcar.optimizer.formulation.spec import ProblemSpec
    from qcar.optimizer.solvers import collocation as co

    if args.smoothing is not None:
        co.SMOOTHING = args.smoothing
    cars = {"linear": ("b1", "b2", "k1", "k2"), "dual-rate": ("b1", "b2", "b2_rebound", "k1", "k2")}
    probs = {name: resolve(ProblemSpec(design=d)) for name, d in cars.items()}
    res: dict[str, dict[str, list[float]]] = {n: {"build": [], "build_cpu": [], "solve": [], "solve_cpu": [],
                                                  "iterations": []} for n in cars}
    last = {}
    for _ in range(args.runs):
        for name, prob in probs.items():
            c0 = _cpu()
            tr = co.Transcription(prob)
            res[name]["build"].append(tr.build_s)
            res[name]["build_cpu"].append(_cpu() - c0)
            c0, t0 = _cpu(), time.perf_counter()
            sol = tr.solve(prob.limits)
            res[name]["solve"].append(time.perf_counter() - t0)
            res[name]["solve_cpu"].append(_cpu() - c0)
            res[name]["iterations"].append(sol.iterations)
            last[name] = (tr, sol)
            print(f"  {name:<10s} build {tr.build_s:6.2f} s, solve {res[name]['solve'][-1]:6.2f} s "
                  f"({sol.iterations} iterations, {sol.status}), objective {sol.objective:.6f}", flush=True)
    print()
    med = {n: {k: statistics.median(v) for k, v in r.items()} for n, r in res.items()}
    heads = ("build s", "build CPU", "solve s", "solve CPU", "iterations")
    print(f"{'':<10s} " + " ".join(f"{h:>{max(8, len(h))}s}" for h in heads))
    for n, m in med.items():
        print(f"{n:<10s} {m['build']:8.2f} {m['build_cpu']:10.2f} {m['solve']:8.2f} {m['solve_cpu']:10.2f} "
              f"{m['iterations']:10.0f}")
    lin, dual = med["linear"], med["dual-rate"]
    print(f"{'ratio':<10s} {dual['build'] / lin['build']:8.2f} {dual['build_cpu'] / lin['build_cpu']:10.2f} "
          f"{dual['solve'] / lin['solve']:8.2f} {dual['solve_cpu'] / lin['solve_cpu']:10.2f} "
          f"{dual['iterations'] / lin['iterations']:10.2f}")
    tr, sol = last["dual-rate"]
    prob = probs["dual-rate"]
    exact = prob.evaluate(sol.values)
    print("\ndual-rate collocation against the exact nonlinear simulator (relative):")
    print("  at its optimum:      "
          + ", ".join(f"{k} {sol.measures[k] / exact[k] - 1:+.1e}" for k in sol.measures))
    fixed = {n: prob.base[n] for n in prob.design}
    fixed["b2_rebound"] = 2 * fixed["b2"]
    colloc, exact = tr.measure(tr.guess(fixed)), prob.evaluate(fixed)
    print("  b2_rebound = 2 b2:   " + ", ".join(f"{k} {colloc[k] / exact[k] - 1:+.1e}" for k in colloc))
    print(machine_line())
    return 0


if __name__ == "__main__":
    sys.exit(main())
