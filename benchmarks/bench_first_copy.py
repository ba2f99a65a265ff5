"""Benchmark: design bounds on every design copy (shipped) against the first copy only.

Run: ``python benchmarks/bench_first_copy.py [--rounds 2]``

The banded NLP carries one copy of the design variables per interval, tied by
equalities ``theta_k = theta_k-1``; the shipped NLP bounds every copy. With
the bounds on the first copy only (the others free, held by the equalities)
IPOPT has fewer bound multipliers, which the issue measured as 1.42x fewer
seconds per solve. This script solves the default problem both ways on the
same :class:`optimizer.collocation.Transcription`, in ``--rounds`` interleaved
rounds: started from the global phase's candidate (the default path of ``qcar
optimize``, with its calibrated limits) and cold from the nominal design.
Reported per variant: iterations, wall and CPU time (median), seconds per
iteration, the collocation objective and the design (the two variants must
find the same optimum; a difference over 0.01 % is flagged).
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time

import numpy as np
from common import machine_line


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=2, help="interleaved rounds (default 2)")
    args = ap.parse_args(argv)
    from qcar.optimizer import globalsearch
    from qcar.optimizer.collocation import Transcription
    from qcar.optimizer.driver import calibrated_limits
    from qcar.optimizer.problem import resolve
    from qcar.optimizer.spec import ProblemSpec

    prob = resolve(ProblemSpec())
    gs = globalsearch.search(prob)
    tr = Transcription(prob)
    w_start = tr.guess(gs.best.solution.values)
    nlp0 = calibrated_limits(prob.limits, tr.measure(w_start), gs.best.solution.measures)
    every = (tr.lbw.copy(), tr.ubw.copy())
    first = (every[0].copy(), every[1].copy())
    np_ = len(prob.design)
    nb = sum(tr.block)
    for k in range(1, tr.k):  # free every copy but the first
        first[0][k * nb:k * nb + np_] = -np.inf
        first[1][k * nb:k * nb + np_] = np.inf
    variants = {"every copy (shipped)": every, "first copy only": first}
    cases = {"started from the global candidate": (nlp0, w_start, True),
             "cold from the nominal design": (dict(prob.limits), None, False)}
    rows: dict[tuple[str, str], list] = {}
    for r in range(args.rounds):
        for case, (limits, w0, started) in cases.items():
            for name, (lb, ub) in variants.items():
                tr.lbw, tr.ubw = lb, ub
                t0, c0 = time.perf_counter(), time.process_time()
                sol = tr.solve(limits, start=w0) if started else tr.solve(limits)
                wall, cpu = time.perf_counter() - t0, time.process_time() - c0
                rows.setdefault((case, name), []).append((wall, cpu, sol))
                print(f"  round {r + 1} {case:<34s} {name:<21s} {wall:6.2f} s (CPU {cpu:5.2f} s) "
                      f"{sol.iterations:3d} iterations, {sol.status}, objective {sol.objective:.6f}",
                      flush=True)
    tr.lbw, tr.ubw = every
    print()
    print(machine_line())
    print("\n| start | design bounds | iterations | median wall (s) | median CPU (s) | CPU s per iteration "
          "| objective (collocation) | design b1, b2, k1, k2 |")
    print("|---|---|---|---|---|---|---|---|")
    for (case, name), runs in rows.items():
        sol = runs[-1][2]
        cpu = statistics.median(c for _, c, _ in runs)
        print(f"| {case} | {name} | {sol.iterations} | {statistics.median(w for w, _, _ in runs):.2f} | "
              f"{cpu:.2f} | {cpu / max(sol.iterations, 1):.3f} | {sol.objective:.6f} | "
              + ", ".join(f"{v:.1f}" for v in sol.values.values()) + " |")
    for case in cases:
        a, b = rows[(case, "every copy (shipped)")][-1][2], rows[(case, "first copy only")][-1][2]
        diff = abs(b.objective / a.objective - 1)
        print(f"{case}: objective differs by {100 * diff:.4f} %"
              + (" (more than 0.01 %: not the same optimum)" if diff > 1e-4 else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
