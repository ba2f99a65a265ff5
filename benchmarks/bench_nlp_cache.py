"""Benchmark: building the default collocation NLP's IPOPT solver against loading it serialised.

Run: ``python benchmarks/bench_nlp_cache.py [--runs 3]``

The question is whether a per-machine cache of the solver (CasADi's
``Function.save`` / ``Function.load`` of the ``nlpsol``) would turn its build
into a cheaper load. Each figure is one fresh process (nothing cached in
CasADi's derivative caches), medians of ``--runs``, interleaved:

* build: :class:`optimizer.collocation.Transcription` of the default
  problem, and within it the ``nlpsol`` of its first solve (the derivative
  functions, their sparsity and colouring): the part a cache would replace;
* save: ``Function.save`` of that solver, and the file's size;
* load: ``Function.load`` of the file in a fresh process;
* overlap: the build in a thread while the global phase
  (:func:`optimizer.globalsearch.search`) runs in the main thread, against
  the two one after the other (CasADi holds the GIL, so a thread cannot
  overlap them; a process could, but its solver would reach the parent only
  serialised, at the load's cost).
"""
from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from common import machine_line

CHILD = r'''
import json, sys, threading, time
import casadi as ca
from qcar.optimizer import collocation as co
from qcar.optimizer.problem import resolve
from qcar.optimizer.solvers import globalsearch
from qcar.optimizer.spec import ProblemSpec

mode, path = sys.argv[1], sys.argv[2]
prob = resolve(ProblemSpec().validate())
out = {}
t0 = time.perf_counter()
if mode == "build":  # the Transcription (its first nlpsol timed apart), then that solver saved
    nlpsol = ca.nlpsol

    def timed(*args, **kw):
        t = time.perf_counter()
        try:
            return nlpsol(*args, **kw)
        finally:
            out["nlpsol"] = out.get("nlpsol", 0.0) + time.perf_counter() - t

    ca.nlpsol = timed
    tr = co.Transcription(prob, first="started")
    ca.nlpsol = nlpsol
    out["build"] = tr.build_s
    # the same solver without the progress callback (a Python object: no file can hold it)
    solver = ca.nlpsol("colloc", "ipopt", tr.nlp, {**co.IPOPT_OPTIONS, **co.STARTED_OPTIONS})
    t = time.perf_counter(); solver.save(path); out["save"] = time.perf_counter() - t
elif mode == "load":
    ca.Function.load(path); out["load"] = time.perf_counter() - t0
elif mode == "serial":
    globalsearch.search(prob)
    co.Transcription(prob, first="started")
    out["serial"] = time.perf_counter() - t0
else:
    th = threading.Thread(target=lambda: co.Transcription(prob, first="started"))
    th.start()
    globalsearch.search(prob)
    th.join()
    out["thread"] = time.perf_counter() - t0
print(json.dumps(out))
'''


def child(mode: str, path: Path) -> dict:
    r = subprocess.run([sys.executable, "-c", CHILD, mode, str(path)], capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"child {mode} failed: {r.stderr.strip()[-400:]}")
    return json.loads(r.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    args = ap.parse_args()
    rows: dict[str, list[float]] = {}
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "colloc.casadi"
        for _ in range(args.runs):
            for mode in ("build", "load", "serial", "thread"):
                for k, v in child(mode, path).items():
                    rows.setdefault(k, []).append(v)
        size = path.stat().st_size
    med = {k: statistics.median(v) for k, v in rows.items()}
    print(f"Transcription build, fresh process: {med['build']:.2f} s, of which its nlpsol "
          f"{med['nlpsol']:.2f} s (what a cache would replace)")
    print(f"Function.save of the solver: {med['save']:.2f} s, {size / 1e6:.0f} MB")
    print(f"Function.load in a fresh process: {med['load']:.2f} s "
          f"({med['load'] / med['nlpsol']:.2f}x the nlpsol it would replace)")
    print(f"global phase then build: {med['serial']:.2f} s; build in a thread beside it: "
          f"{med['thread']:.2f} s")
    print(machine_line())


if __name__ == "__main__":
    main()
