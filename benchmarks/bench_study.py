"""Benchmark: a 10,000-design ``sample`` study end to end vs a naive lsim loop.

Run: ``python benchmarks/bench_study.py [--runs 3] [--naive 200] [--n 10000]``

* Study: ``qcar study`` as a whole process (imports, validation, batched
  simulation on all local cores, stationary Lyapunov values, cases.csv,
  study.json and plots) for ``n`` LHS designs of b1, b2, k1, k2 on the
  default scenario (iso8608:C, 40 km/h, 4 s + 2 s lead-in, dt = 1 ms).
  Median wall time of ``--runs`` runs.
* Naive: a Python loop calling ``scipy.signal.lsim`` once per design on the
  same scenario, followed by the same Wk weighting and metrics per design.
  Only ``--naive`` designs are timed and the time is extrapolated linearly to
  ``n`` designs (reported as such). Median of ``--runs`` runs.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from common import machine_line, timed

STUDY = """name = "bench-sample"
kind = "sample"
model = "seat3"
n = {n}
method = "lhs"
seed = 1

[ranges]
b1 = [400.0, 1700.0]
b2 = [800.0, 3100.0]
k1 = [4000.0, 17000.0]
k2 = [12000.0, 48000.0]
"""


def run_study(n: int, workdir: Path) -> float:
    f = workdir / "bench.toml"
    f.write_text(STUDY.format(n=n))
    out = Path(tempfile.mkdtemp(dir=workdir)) / "out"  # a fresh folder: a finished one is refused
    wall, r = timed([sys.executable, "-m", "qcar", "study", str(f), "--out", str(out),
                     "--quiet"])
    if r.returncode != 0:
        raise SystemExit(f"qcar study failed: {r.stderr}")
    rows = (out / "cases.csv").read_text().count("\n") - 1
    assert rows == n, rows
    return wall


def naive(n: int) -> float:
    """Seconds for ``n`` designs, one ``scipy.signal.lsim`` call each."""
    from qcar.models import SEAT3, Scenario, weighting
    from qcar.models.linear import Simulation
    from qcar.models.metrics import METRIC_SIGNALS, batch_metrics
    from scipy import signal

    sc = Scenario()
    u = sc.road_samples()
    t = sc.grid() - sc.grid()[0]
    rng = np.random.default_rng(1)
    lead = sc.lead_steps
    want = tuple(dict.fromkeys(METRIC_SIGNALS + ("seat_acc", "body_acc")))
    t0 = time.perf_counter()
    for _ in range(n):
        p = {"b1": rng.uniform(400, 1700), "b2": rng.uniform(800, 3100),
             "k1": rng.uniform(4000, 17000), "k2": rng.uniform(12000, 48000)}
        ss = SEAT3.matrices(SEAT3.params(p), want)
        x0 = np.zeros(SEAT3.nstates)
        x0[:SEAT3.ndof] = u[0]
        sys_ = signal.StateSpace(ss.A[0], ss.B0[0][:, None], ss.C[0], ss.D0[0][:, None])
        _, y, _ = signal.lsim(sys_, U=u, T=t, X0=x0)
        y = y.T[None]  # (1, ny, T)
        sig = {name: y[:, i, lead:] for i, name in enumerate(want)}
        sig["seat_wacc"] = weighting.apply(y[:, want.index("seat_acc")], sc.dt, "wk", lead * sc.dt)[:, lead:]
        sig["body_wacc"] = weighting.apply(y[:, want.index("body_acc")], sc.dt, "wk", lead * sc.dt)[:, lead:]
        sim = Simulation(t=t[lead:], road=u[lead:], signals=sig, params=p, model=SEAT3, scenario=sc,
                         static_load=np.atleast_1d(SEAT3.static_wheel_load(SEAT3.params(p))))
        batch_metrics(sim)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=10_000)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--naive", type=int, default=200, help="designs timed in the naive loop")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        study = [run_study(args.n, Path(d)) for _ in range(args.runs)]
    nv = [naive(args.naive) * args.n / args.naive for _ in range(args.runs)]
    ms, mn = statistics.median(study), statistics.median(nv)
    print(f"qcar study, {args.n} LHS designs end to end: median {ms:.2f} s "
          f"(runs: {', '.join(f'{x:.2f}' for x in study)})")
    print(f"naive lsim loop: {args.naive} designs timed, extrapolated to {args.n}: median {mn:.1f} s "
          f"(runs: {', '.join(f'{x:.1f}' for x in nv)})")
    print(f"ratio naive / study: {mn / ms:.1f}x")
    print(machine_line())


if __name__ == "__main__":
    main()
