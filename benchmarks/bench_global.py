"""Benchmark: ``qcar optimize`` and ``qcar pareto`` against pymoo's NSGA-II on the same
batched evaluator, under the same limits.

Run: ``python benchmarks/bench_global.py [--evals 2000,5000,10000] [--seeds 1,2,3]``
(needs the ``bench`` extra: ``pip install ".[bench]"``, which brings pymoo).

* **The problem**: the default one (seat3, 40 km/h, class C, seed 1, 4 s; b1, b2, k1,
  k2 within 0.5x-2x nominal), every peak limit at the exact nominal design's own value.
* **NSGA-II** (pymoo, population 100, its default operators): two objectives,
  a_w and the peak suspension deflection, with the seat-deflection and tyre-load
  limits as constraints. Every generation is *one* batched
  ``qcar.models.linear.simulate`` of the whole population, scored with qcar's own
  measures (``optimizer.objectives``): the evaluator qcar's global phase uses.
  Its wall time is measured in this process (no import or start-up cost).
* **qcar**: ``qcar optimize`` and ``qcar pareto --tradeoff susp_defl``: the default
  15-point front (``--method shooting``), the same with ``--points 20``, and
  ``--method collocation`` (skip it with ``--no-collocation``); each a whole process
  with its defaults (imports and output files included).
* **Equal limits and strict feasibility**: NSGA-II is run twice: with the status
  rule's 0.1 % on its constraints (a design counts when it holds every limit within
  0.1 % on exact re-simulation, as qcar's status rule accepts), and held to the exact
  limits (``--strict-evals``), which is what the shooting front's points hold. The
  largest excess of each qcar front's points is printed.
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
from common import machine_line, objective_of, timed_cpu

QCAR = [sys.executable, "-m", "qcar"]
TOL = 1e-3          # the status rule's tolerance, given to both
DOMINATE = 1e-3     # "dominates by more than 0.1 %"


def evaluator(problem):
    """Batched exact evaluation: designs (N, 4) -> a_w, susp_defl, seat_defl, tire_load (N each)."""
    from qcar.models.linear import simulate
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


def nsga2(problem, evals: int, seed: int, tol: float = TOL):
    """NSGA-II on (a_w, susp_defl) with the other limits (times ``1 + tol``) as constraints;
    wall and CPU time (s) and all evaluated designs."""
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
            out["G"] = np.column_stack([m[:, 2] / (lim["seat_defl"] * (1 + tol)) - 1,
                                        m[:, 3] / (lim["tire_load"] * (1 + tol)) - 1])

    t0, c0 = time.perf_counter(), time.process_time()
    minimize(Car(), NSGA2(pop_size=100), ("n_eval", evals), seed=seed, verbose=False)
    return time.perf_counter() - t0, time.process_time() - c0, np.vstack(seen)


def feasible_points(m: np.ndarray, problem, tol: float = TOL) -> np.ndarray:
    """(x, y) scaled by nominal of the designs that hold seat_defl and tire_load within ``tol``."""
    lim, nom = problem.limits, problem.nominal
    ok = (m[:, 2] <= lim["seat_defl"] * (1 + tol)) & (m[:, 3] <= lim["tire_load"] * (1 + tol))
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


def max_dominance(a: np.ndarray, b: np.ndarray) -> float:
    """The largest margin by which a point of ``b`` dominates a point of ``a``: over the
    pairs with b at least as good in both coordinates, max(1 - b / a) in either (0: none)."""
    worst = 0.0
    for p in a:
        le = (b[:, 0] <= p[0]) & (b[:, 1] <= p[1])
        if le.any():
            worst = max(worst, float(np.max(1.0 - b[le] / p)))
    return worst


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--evals", default="2000,5000,10000", help="NSGA-II evaluation budgets")
    ap.add_argument("--seeds", default="1,2,3", help="NSGA-II seeds")
    ap.add_argument("--strict-evals", default="10000",
                    help="budgets of NSGA-II held to the exact limits (tolerance 0); '' for none")
    ap.add_argument("--no-collocation", action="store_true",
                    help="skip the collocation front (qcar pareto --method collocation, the slow one)")
    args = ap.parse_args(argv)
    evals = [int(v) for v in args.evals.split(",") if v]
    strict = [int(v) for v in args.strict_evals.split(",") if v]
    seeds = [int(v) for v in args.seeds.split(",")]
    from qcar.optimizer.problem import resolve
    from qcar.optimizer.spec import ProblemSpec

    prob = resolve(ProblemSpec())
    nom, lim = prob.nominal, prob.limits

    def scaled(m):
        return np.column_stack([m[:, 1] / nom["susp_defl"], m[:, 0] / nom["wrms"]])

    fronts, times = {}, {}
    runs = [("qcar pareto", []), ("qcar pareto --points 20", ["--points", "20"])]
    if not args.no_collocation:
        runs.append(("qcar pareto --method collocation", ["--method", "collocation"]))
    with tempfile.TemporaryDirectory() as work:
        work = Path(work)
        w_opt, c_opt, r = timed_cpu([*QCAR, "optimize", "--out", str(work / "opt")])
        odoc = json.loads((work / "opt" / "optimum.json").read_text())
        print(f"qcar optimize: a_w {objective_of(odoc):.5f} ({odoc['status']}), {w_opt:.1f} s wall, "
              f"{c_opt:.1f} s CPU")
        for k, (name, extra) in enumerate(runs):
            out = work / f"par{k}"
            w_par, c_par, r = timed_cpu([*QCAR, "pareto", "--tradeoff", "susp_defl", "--quiet", *extra,
                                         "--out", str(out)])
            if not (out / "pareto.csv").exists():
                raise SystemExit(f"{name} wrote no pareto.csv: {r.stderr.strip()}")
            rows = list(csv.DictReader(io.StringIO((out / "pareto.csv").read_text())))
            ok = [x for x in rows if x["status"] == "optimal"]
            fronts[name] = np.array([[float(x["suspension_defl_max"]) / nom["susp_defl"],
                                      float(x["objective"]) / nom["wrms"]] for x in ok])
            times[name] = (w_par, c_par)
            worst = max(-float(v) for x in ok for c, v in x.items() if c.endswith("_margin"))
            print(f"{name}: {len(ok)}/{len(rows)} points verified, largest excess over a limit "
                  f"{100 * max(worst, 0):.4f}%, {w_par:.1f} s wall, {c_par:.1f} s CPU")
    y_max = 1.001 * max(f[:, 1].max() for f in fronts.values())
    refs = {"near nominal": (1.0, 1.0), "whole range": (1.0, y_max)}
    table = []
    for tol, budgets in ((TOL, evals), (0.0, strict)):
        for n in budgets:
            runs = []
            for s in seeds:
                wall, cpu, m = nsga2(prob, n, s, tol)
                pts = feasible_points(m, prob, tol)
                ok = pts[:, 0] <= 1 + tol
                best = float(pts[ok, 1].min() * nom["wrms"]) if ok.any() else float("nan")
                nd = nondominated(pts)
                run = {"wall": wall, "cpu": cpu, "best": best,
                       **{f"hv {k}": hypervolume(pts, ref) for k, ref in refs.items()}}
                for name, q in fronts.items():
                    run[f"{name} dominated"] = dominated_share(q, pts)
                    run[f"{name} max dominance"] = max_dominance(q, pts)
                    run[f"{name} dominates"] = dominated_share(nd, q)
                runs.append(run)
                print(f"  NSGA-II {n} evals, tolerance {tol:g}, seed {s}: {wall:.1f} s, best a_w {best:.5f}, "
                      f"HV {run['hv near nominal']:.5f} / {run['hv whole range']:.5f}, "
                      + ", ".join(f"{k} {v:.4f}" for k, v in run.items() if "domin" in k))
            table.append((n, tol, {k: statistics.median(r[k] for r in runs) for k in runs[0]}))
    print(f"\nlimits (exact nominal): {json.dumps({k: round(v, 6) for k, v in lim.items()})}; "
          f"whole-range reference a_w / nominal {y_max:.4f}")
    print("| front | points verified | HV near nominal | HV whole range | wall (CPU) |")
    print("|---|---|---|---|---|")
    for name, q in fronts.items():
        wall, cpu = times[name]
        print(f"| {name} | {len(q)} | {hypervolume(q, refs['near nominal']):.5f} | "
              f"{hypervolume(q, refs['whole range']):.5f} | {wall:.1f} s ({cpu:.1f} s) |")
    names = list(fronts)
    print(f"\n| NSGA-II (median of {len(seeds)} seeds) | tolerance | best a_w (m/s²) | HV near nominal | "
          "HV whole range | "
          + " | ".join(f"{q}: points dominated by > 0.1 % / largest margin / NSGA-II points it dominates"
                       for q in names) + " | wall (CPU) |")
    print("|---" * (6 + len(names)) + "|")
    for n, tol, med in table:
        cells = " | ".join(f"{med[f'{q} dominated']:.0%} / {100 * med[f'{q} max dominance']:.2f} % / "
                           f"{med[f'{q} dominates']:.0%}" for q in names)
        print(f"| {n} evaluations | {100 * tol:g} % | {med['best']:.5f} | {med['hv near nominal']:.5f} | "
              f"{med['hv whole range']:.5f} | {cells} | {med['wall']:.1f} s ({med['cpu']:.1f} s) |")
    print(machine_line())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
