"""Benchmark of the nonlinear quarter car's event-located exact stepper against today's linear
``simulate()``, on the default scenario (ISO 8608 class C, 40 km/h, 4 s, dt = 1 ms, 5 s lead-in),
N = 1 and N = 9 designs, in one run.

Run: ``python benchmarks/bench_nonlinear.py [--repeat 5]``

Each figure is the median CPU time (``time.process_time``) of ``--repeat`` calls, the rows
interleaved call by call so that a change in machine load hits all alike; the road samples
are made once and shared. The nonlinear car is dual-rate: ``b2_rebound = 2 b2`` and
``b1_rebound = 2 b1`` (the issue's goal: at most 3 times the linear car's time), and, as
extra rows, the same with bump stops and tyre lift-off (on the random road they rarely act);
each by the compiled kernel (when numba is installed; its one-off import and load, ~0.5 s,
is outside the timing) and by the NumPy stepper.
"""
from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from common import machine_line
from qcar.models import SEAT3, Scenario, nonlinear, simulate
from qcar.models.nonlinear import simulate as simulate_any


def designs(n: int) -> dict:
    """n designs around the nominal car (b2 and k2 varied), linear."""
    if n == 1:
        return {}
    return {"b2": np.linspace(1000.0, 3000.0, n), "k2": np.linspace(18000.0, 30000.0, n)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    sc = Scenario()
    u = sc.road_samples()
    rows = {}

    def run(p: dict, kernel: bool):
        nonlinear.USE_KERNEL = kernel
        return simulate_any(SEAT3, p, sc, road_samples=u)

    for n in (1, 9):
        lin = designs(n)
        b2 = lin.get("b2", SEAT3.nominal["b2"])
        dual = {**lin, "b2_rebound": 2.0 * np.asarray(b2), "b1_rebound": 2.0 * SEAT3.nominal["b1"]}
        full = {**dual, "stop_gap_compression": 0.03, "stop_gap_rebound": 0.03, "stop_k": 2e5,
                "tire_lift_off": 1}
        cases = {"linear simulate()": lambda p=lin: simulate(SEAT3, p, sc, road_samples=u)}
        for kernel in ([True] if nonlinear._kernel() is not None else []) + [False]:
            tag = " (kernel)" if kernel else " (numpy)"
            cases["dual-rate" + tag] = lambda p=dual, k=kernel: run(p, k)
            cases["dual-rate + stops + lift-off" + tag] = lambda p=full, k=kernel: run(p, k)
        for f in cases.values():  # warm-up: imports, caches
            f()
        times = {k: [] for k in cases}
        events = {}
        for _ in range(args.repeat):
            for k, f in cases.items():
                t0 = time.process_time()
                sim = f()
                times[k].append(time.process_time() - t0)
                if hasattr(sim, "counts"):
                    events[k] = sim.counts["events"]
        for k in cases:
            rows[(n, k)] = (statistics.median(times[k]), events.get(k))
    print(f"{'N':>3}  {'case':<39} {'CPU s':>8} {'ratio':>6} {'events':>7}")
    for (n, k), (t, ev) in rows.items():
        base = rows[(n, "linear simulate()")][0]
        print(f"{n:>3}  {k:<39} {t:8.4f} {t / base:6.2f} {'' if ev is None else ev:>7}")
    print(machine_line())


if __name__ == "__main__":
    main()
