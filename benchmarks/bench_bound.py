"""Benchmark of the clairvoyant active bound on the default record (4 s with its 5 s lead-in).

Run: ``python benchmarks/bench_bound.py [--forces 500,1000,2000] [--repeat 1]``

For each force limit: the bound's re-simulated a_w against the passive nominal car, its wall
and CPU time (build and solve, the back-off's re-solves included), its IPOPT iterations; then
the bound at the middle force limit again from a second start (a random force within the limit,
not the passive car) and the relative difference of the two a_w (the problem is convex: they
must agree within 0.1 %). Goal: one bound at most 10 s on 2 cores. The machine's load is printed
beside the figures (:func:`common.machine_line`).
"""
from __future__ import annotations

import argparse
import time

import numpy as np
from common import machine_line
from qcar.optimizer.formulation.problem import resolve
from qcar.optimizer.formulation.spec import ProblemSpec
from qcar.optimizer.optimization.bound import active_bound
from qcar.optimizer.solvers.activebound import BoundTranscription


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--forces", default="500,1000,2000")
    args = ap.parse_args()
    forces = [float(f) for f in args.forces.split(",")]
    print(machine_line())
    prob = resolve(ProblemSpec())
    print(f"passive nominal a_w {prob.nominal['wrms']:.6g} m/s^2")
    rows = []
    for fm in forces:
        w0, c0 = time.perf_counter(), time.process_time()
        res = active_bound(prob, fm)
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0
        rows.append((fm, res))
        print(f"force_max {fm:6g} N: a_w {res.objective_resim:.6g} m/s^2 ({res.status}, "
              f"{100 * (1 - res.objective_resim / prob.nominal['wrms']):.1f}% below nominal), "
              f"{res.iterations} iterations, back-off {res.backoff_rounds}, wall {wall:.1f} s "
              f"(build {res.build_s:.1f} s, solve {res.solve_s:.1f} s), CPU {cpu:.1f} s; "
              f"force r.m.s. {res.control['force_rms']:.4g} N, mean power {res.control['power_mean']:.4g} W")
    fm = forces[len(forces) // 2]
    first = dict(rows)[fm]
    tr = BoundTranscription(prob, fm)
    start = np.random.default_rng(1).uniform(-fm, fm, tr.k + 1)
    w0 = time.perf_counter()
    again = active_bound(prob, fm, start=start, transcription=tr)
    rel = abs(again.objective_resim / first.objective_resim - 1)
    print(f"second start at {fm:g} N (random force): a_w {again.objective_resim:.6g} ({again.status}, "
          f"{again.iterations} iterations, wall {time.perf_counter() - w0:.1f} s); "
          f"relative difference {rel:.2e} ({'within' if rel <= 1e-3 else 'NOT within'} 0.1%)")
    print(machine_line())


if __name__ == "__main__":
    main()
