"""Benchmark of the controlled suspensions: the LQR design with its stationary values, and the
semi-active simulation against the nonlinear simulator's passive dual-rate car, in one run.

Run: ``python benchmarks/bench_control.py [--repeat 7]``

Each figure is the median CPU time (``time.process_time``) of ``--repeat`` calls, the rows
interleaved call by call so that a change in machine load hits all alike; the road samples are
made once and shared. Goals: the LQR design (Riccati equation, seat3 with its 8 Wk states) and
its stationary r.m.s. values (Lyapunov) at most 50 ms; ``skyhook`` simulated at most 1.5 times
the time of a passive dual-rate car (``b2_rebound = 2 b2``) by the same event-located stepper,
default scenario (ISO 8608 class C, 40 km/h, 4 s, dt = 1 ms, 5 s lead-in), kernel and NumPy.
"""
from __future__ import annotations

import argparse
import statistics
import time

from common import machine_line
from qcar.models import SEAT3, Scenario, control, lqr, nonlinear


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()
    sc = Scenario()
    u = sc.road_samples()
    law = control.parse("lqr")
    p = SEAT3.params({})

    def design():
        return lqr.design(SEAT3, p, law).stationary("C", sc.speed)

    cases = {"LQR design + stationary values": design}
    for kernel in ([True] if nonlinear._kernel() is not None else []) + [False]:
        tag = " (kernel)" if kernel else " (numpy)"

        def dual(k=kernel):
            nonlinear.USE_KERNEL = k
            return nonlinear.simulate(SEAT3, {"b2_rebound": 2 * SEAT3.nominal["b2"]}, sc, road_samples=u)

        def sky(k=kernel):
            nonlinear.USE_KERNEL = k
            return nonlinear.simulate(SEAT3, {}, sc, road_samples=u, control="skyhook")

        cases["passive dual-rate" + tag] = dual
        cases["skyhook" + tag] = sky
    for f in cases.values():  # warm-up: imports, caches
        f()
    times = {k: [] for k in cases}
    for _ in range(args.repeat):
        for k, f in cases.items():
            t0 = time.process_time()
            f()
            times[k].append(time.process_time() - t0)
    med = {k: statistics.median(v) for k, v in times.items()}
    print(f"{'case':<34} {'CPU s':>8} {'ratio':>6}")
    for k, t in med.items():
        base = med.get(k.replace("skyhook", "passive dual-rate"), t)
        print(f"{k:<34} {t:8.4f} {t / base:6.2f}")
    print(machine_line())


if __name__ == "__main__":
    main()
