"""Benchmark: ``qcar optimize`` and ``qcar pareto`` against pymoo's NSGA-II on the same
batched evaluator, under the same limits.

Run: ``python benchmarks/bench_global.py [--evals 2000,5000,10000] [--seeds 1,2,3]``
(needs the ``bench`` extra: ``pip install ".[bench]"``, which brings pymoo).

* **The problem**: the default one (seat3, 40 km/h, class C, seed 1, 4 s; b1, b2, k1,
  k2 within 0.5x-2x nominal), every peak limit at the exact nominal design's own value.
* **NSGA-II** (pymoo, population 100, its default operators): two objectives,
  a_w and the peak suspension deflection, with the seat-deflection and tyre-load
  limits as constraints. Every generation is *one* batched
  ``qcar.models.simulate.simulate`` of the whole population, scored with qcar's own
  measures (``optimizer.objectives``): the evaluator qcar's global phase uses.
  Its wall time is measured in this process (no import or start-up cost).
* **qcar**: ``qcar optimize`` and ``qcar pareto --tradeoff susp_defl`` (15 points),
  each a whole process with its defaults (imports and output files included).
* **Equal limits and strict feasibility**: a design counts when it holds every limit
  within the status rule's 0.1 % on exact re-simulation, for both (NSGA-II's
  constraints are given the same 0.1 %).
* **Measures**, objectives scaled by the nominal design's (x = susp_defl / nominal,
  y = a_w / nominal):

  - *optimize*: the best a_w with susp_defl also within its limit;
  - *hypervolume* (pymoo's ``HV``) of the feasible points, near nominal (reference
    point (1, 1): the region that beats the nominal design on both) and over the
    whole range (reference (1, y_max), y_max = 1.001 x qcar's tight-end a_w, the same
    for every method in one run);
  - *coverage*: the share of qcar's front points that some NSGA-II point dominates by
    more than 0.1 % (at least as good in both, 0.1 % better in one), and the share of
    NSGA-II's non-dominated points that a qcar point dominates;
  - wall time.

  Each NSGA-II figure is the median over the seeds. Ends with the README table rows.
"""
from __future__ import annotations

import argparse
import csv
import io
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from common import machine_line, objective_of, timed

QCAR = [sys.executable, "-m", "qcar"]
TOL = 1e-3          # the status rule's tolerance, given to both
DOMINATE = 1e-3     # "dominates by more than 0.1 %"


def evaluator(problem):
    """Batched exact evaluation: designs (N, 4) -> a_w, susp_defl, seat_defl, tire_load (N each)."""
    from qcar.models.simulate import simulate
    from qcar.optimizer.objectives import measure_simulation

    names = ("wrms", "susp_defl", "seat_defl", "tire_load")

    def evaluate(x: np.ndarray) -> np.ndarray:
        p = dict(problem.base)
        for j, n in enumerate(problem.design):
            p[n] = x[:, j]
        sim = simulate(problem.model, p, problem.scenario,
                       outputs=("seat_acc", "seat_defl", "susp_defl", "tire_force"))
        return np.array([[measure_simulation(sim, names, i)[n] for n in names] for i in range(len(x))])

    return evaluate


def nsga2(problem, evals: int, seed: int):
    """NSGA-II on (a_w, susp_defl) with the other limits as constraints; all evaluated designs."""
    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.core.problem import Problem
    from pymoo.optimize import minimize

    ev = evaluator(problem)
    lim = problem.limits
    seen: list[np.ndarray] = []

    class Car(Problem):
        def __init__(self):
            lo = [problem.bounds[n][0] for n in problem.design]
            hi = [problem.bounds[n][1] for n in problem.design]
            super().__init__(n_var=len(lo), n_obj=2, n_ieq_constr=2, xl=np.array(lo), xu=np.array(hi))

        def _evaluate(self, x, out, *args, **kwargs):
            m = ev(x)
            seen.append(m)
            out["F"] = m[:, :2]
            out["G"] = np.column_stack([m[:, 2] / (lim["seat_defl"] * (1 + TOL)) - 1,
                                        m[:, 3] / (lim["tire_load"] * (1 + TOL)) - 1])

    t0 = time.perf_counter()
    minimize(Car(), NSGA2(pop_size=100), ("n_eval", evals), seed=seed, verbose=False)
    return time.perf_counter() - t0, np.vstack(seen)


def feasible_points(m: np.ndarray, problem) -> np.ndarray:
    """(x, y) scaled by nominal of the designs that hold seat_defl and tire_load within 0.1 %."""
    lim, nom = problem.limits, problem.nominal
    ok = (m[:, 2] <= lim["seat_defl"] * (1 + TOL)) & (m[:, 3] <= lim["tire_load"] * (1 + TOL))
    return np.column_stack([m[ok, 1] / nom["susp_defl"], m[ok, 0] / nom["wrms"]])


def nondominated(pts: np.ndarray) -> np.ndarray:
    """The non-dominated subset of (x, y) points (both minimised)."""
    from pymoo.util.nds.non_dominated_sorting import find_non_dominated

    return pts[find_non_dominated(pts)] if len(pts) else pts


def hypervolume(pts: np.ndarray, ref: tuple[float, float]) -> float:
    """pymoo's HV of the points below ``ref`` (0 if none)."""
    from pymoo.indicators.hv import HV

    inside = pts[(pts[:, 0] < ref[0]) & (pts[:, 1] < ref[1])] if len(pts) else pts
    return float(HV(ref_point=np.array(ref))(inside)) if len(inside) else 0.0


def dominated_share(a: np.ndarray, b: np.ndarray) -> float:
    """Share of points of ``a`` that some point of ``b`` dominates by more than 0.1 %."""
    if not len(a):
        return float("nan")
    n = 0
    for p in a:
        le = (b[:, 0] <= p[0]) & (b[:, 1] <= p[1])
        better = (b[:, 0] < p[0] * (1 - DOMINATE)) | (b[:, 1] < p[1] * (1 - DOMINATE))
        n += bool(np.any(le & better))
    return n / len(a)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--evals", default="2000,5000,10000", help="NSGA-II evaluation budgets")
    ap.add_argument("--seeds", default="1,2,3", help="NSGA-II seeds")
    args = ap.parse_args(argv)
    evals = [int(v) for v in args.evals.split(",")]
    seeds = [int(v) for v in args.seeds.split(",")]
    from qcar.optimizer.problem import build_problem

    prob = build_problem()
    nom, lim = prob.nominal, prob.limits
    with tempfile.TemporaryDirectory() as work:
        work = Path(work)
        w_opt, r = timed([*QCAR, "optimize", "--out", str(work / "opt")])
        odoc = json.loads((work / "opt" / "optimum.json").read_text())
        w_par, r = timed([*QCAR, "pareto", "--tradeoff", "susp_defl", "--quiet", "--out", str(work / "par")])
        if not (work / "par" / "pareto.csv").exists():
            raise SystemExit(f"qcar pareto wrote no pareto.csv: {r.stderr.strip()}")
        rows = list(csv.DictReader(io.StringIO((work / "par" / "pareto.csv").read_text())))
    q_pts = np.array([[float(x["suspension_defl_max"]) / nom["susp_defl"],
                       float(x["objective"]) / nom["wrms"]] for x in rows if x["status"] == "optimal"])
    y_max = 1.001 * q_pts[:, 1].max()
    refs = {"near nominal": (1.0, 1.0), "whole range": (1.0, y_max)}
    q = {"optimize": objective_of(odoc), "optimize_status": odoc["status"], "optimize_s": w_opt,
         "pareto_s": w_par, "points": len(rows), "verified": len(q_pts),
         **{f"hv {k}": hypervolume(q_pts, ref) for k, ref in refs.items()}}
    print(f"qcar optimize: a_w {q['optimize']:.5f} ({q['optimize_status']}), {w_opt:.1f} s; "
          f"qcar pareto: {q['verified']}/{q['points']} points verified, {w_par:.1f} s")
    table = []
    for n in evals:
        runs = []
        for s in seeds:
            wall, m = nsga2(prob, n, s)
            pts = feasible_points(m, prob)
            ok = pts[:, 0] <= 1 + TOL
            best = float(pts[ok, 1].min() * nom["wrms"]) if ok.any() else float("nan")
            nd = nondominated(pts)
            runs.append({"wall": wall, "best": best,
                         **{f"hv {k}": hypervolume(pts, ref) for k, ref in refs.items()},
                         "q_dominated": dominated_share(q_pts, pts),
                         "n_dominated": dominated_share(nd, q_pts)})
            print(f"  NSGA-II {n} evals seed {s}: {wall:.1f} s, best a_w {best:.5f}, "
                  f"HV {runs[-1]['hv near nominal']:.5f} / {runs[-1]['hv whole range']:.5f}, "
                  f"qcar points dominated by >0.1%: {runs[-1]['q_dominated']:.0%}")
        med = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
        table.append((n, med))
    print(f"\nlimits (exact nominal): {json.dumps({k: round(v, 6) for k, v in lim.items()})}")
    print("| method | best a_w (m/s²) | HV near nominal | HV whole range | qcar points dominated by > 0.1% "
          "| NSGA-II front points dominated by qcar | wall time |")
    print("|---|---|---|---|---|---|---|")
    print(f"| qcar optimize / qcar pareto (15 points) | {q['optimize']:.5f} | {q['hv near nominal']:.5f} | "
          f"{q['hv whole range']:.5f} | - | - | {q['optimize_s']:.1f} s / {q['pareto_s']:.1f} s |")
    for n, med in table:
        print(f"| NSGA-II, {n} evaluations (median of {len(seeds)} seeds) | {med['best']:.5f} | "
              f"{med['hv near nominal']:.5f} | {med['hv whole range']:.5f} | {med['q_dominated']:.0%} | "
              f"{med['n_dominated']:.0%} | {med['wall']:.1f} s |")
    print(machine_line())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
