"""Benchmark: CasADi ``expand=True`` on the default collocation NLP, for a Pareto sweep.

Run: ``python benchmarks/bench_expand.py [--limits 3] [--rounds 2]``

Builds the default problem's :class:`optimizer.collocation.Transcription`
once, then two IPOPT solvers of the same NLP with the same options: the
shipped one (MX function evaluations) and one with ``expand=True`` (the NLP
expanded to an SX graph before the solver is built). Each solves the same
``--limits`` suspension-deflection limits of the default front (equally spaced
between 0.94x and 1.0x the nominal peak), cold from the nominal design, in
``--rounds`` interleaved rounds. Reported: the build time of each solver, the
median wall and process CPU time per solve, the iterations and the objective
of every solve (the two must agree), and the number of solves after which the
expanded solver has paid for its build: what a 15-point front (17 solves with
the range) would gain or lose.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time

import casadi as ca
import numpy as np
from common import machine_line


def cpu_time() -> float:
    """CPU time (user + system, s) of this process so far."""
    return time.process_time()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--limits", type=int, default=3, help="limits solved per round (default 3)")
    ap.add_argument("--rounds", type=int, default=2, help="interleaved rounds (default 2)")
    args = ap.parse_args(argv)
    from qcar.optimizer.collocation import IPOPT_OPTIONS, Transcription
    from qcar.optimizer.problem import resolve
    from qcar.optimizer.spec import ProblemSpec

    prob = resolve(ProblemSpec())
    prob.limits.setdefault("susp_defl", prob.nominal["susp_defl"])
    t0 = time.perf_counter()
    tr = Transcription(prob)
    build_tr = time.perf_counter() - t0
    solvers, build = {}, {}
    for name, extra in (("MX (shipped)", {}), ("expand=True", {"expand": True})):
        t0, c0 = time.perf_counter(), cpu_time()
        solvers[name] = ca.nlpsol(f"bench_{len(solvers)}", "ipopt", tr._nlp, {**IPOPT_OPTIONS, **extra})
        build[name] = (time.perf_counter() - t0, cpu_time() - c0)
        print(f"  built {name:<13s} {build[name][0]:7.2f} s (CPU {build[name][1]:.2f} s)", flush=True)
    nominal = prob.nominal["susp_defl"]
    limits = np.linspace(0.94, 1.0, args.limits) * nominal
    walls = {n: [] for n in solvers}
    cpus = {n: [] for n in solvers}
    objs: dict[str, list[float]] = {n: [] for n in solvers}
    for r in range(args.rounds):
        for lim in limits:
            own = dict(prob.limits, susp_defl=float(lim))
            p = tr.parameters(own)
            for name, solver in solvers.items():
                t0, c0 = time.perf_counter(), cpu_time()
                res = solver(x0=tr.w_nominal, lbx=tr.lbw, ubx=tr.ubw, lbg=tr.lbg, ubg=tr.ubg, p=p)
                wall, cpu = time.perf_counter() - t0, cpu_time() - c0
                st = solver.stats()
                walls[name].append(wall)
                cpus[name].append(cpu)
                objs[name].append(float(res["f"]))
                print(f"  round {r + 1} limit {lim:.6f} m {name:<13s} {wall:6.2f} s (CPU {cpu:5.2f} s) "
                      f"{st['iter_count']:3d} iterations, {st['return_status']}, f {float(res['f']):.8f}",
                      flush=True)
    print()
    print(machine_line())
    print(f"Transcription build (shared): {build_tr:.2f} s; {tr.nlp_variables} variables; "
          f"{args.limits} limits x {args.rounds} rounds, cold from the nominal design")
    print("\n| solver | build wall (s) | build CPU (s) | median solve wall (s) | median solve CPU (s) |")
    print("|---|---|---|---|---|")
    for name in solvers:
        print(f"| {name} | {build[name][0]:.2f} | {build[name][1]:.2f} | "
              f"{statistics.median(walls[name]):.2f} | {statistics.median(cpus[name]):.2f} |")
    a, b = "MX (shipped)", "expand=True"
    diff = max(abs(x - y) / abs(x) for x, y in zip(objs[a], objs[b]))
    saved = statistics.median(cpus[a]) - statistics.median(cpus[b])
    extra = build[b][1] - build[a][1]
    print(f"\nlargest relative objective difference between the two: {diff:.2e}")
    if saved > 0:
        print(f"expand=True saves {saved:.2f} s CPU per solve and costs {extra:.2f} s CPU more to build: "
              f"it pays after {extra / saved:.1f} solves (a 15-point front has 17)")
    else:
        print(f"expand=True saves nothing per solve ({-saved:.2f} s CPU slower) and costs {extra:.2f} s CPU "
              "more to build")
    return 0


if __name__ == "__main__":
    sys.exit(main())
