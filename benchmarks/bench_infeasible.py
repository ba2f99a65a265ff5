"""Benchmark: an infeasible default-scenario ``qcar optimize``, as a whole process.

Run: ``python benchmarks/bench_infeasible.py [--runs 3] [--limit susp_defl=0.012]``

``qcar optimize --limit susp_defl=0.012`` on the paper's scenario (4 s of class C
at 40 km/h, the other limits at the nominal design's own peaks) asks for less
rattle space than any design within the bounds reaches: the exact tight end is
about 0.0146 m. Before the infeasibility search it took 123 s and 113 IPOPT
iterations to say so (shooting: 6 s), without saying how far off the limit was.

Times ``--runs`` runs of each method (collocation, the default, and shooting),
interleaved, and prints the median wall time and CPU time (user + system; on a
loaded machine the wall time measures the queue too) of each, the status and
the message of the last run, and the goal: the default method's run ends in
at most 15 s on 2 cores. Each run must end ``infeasible`` with exit status 1.
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
from pathlib import Path

from common import machine_line, timed_cpu

QCAR = [sys.executable, "-m", "qcar"]
GOAL_S = 15.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3, help="runs per method (default 3)")
    ap.add_argument("--limit", default="susp_defl=0.012", help="the unreachable limit (default %(default)s)")
    args = ap.parse_args()
    times: dict[str, list[tuple[float, float]]] = {"collocation": [], "shooting": []}
    last: dict[str, dict] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.runs):
            for method in times:
                out = Path(tmp) / f"{method}{k}"
                wall, cpu, r = timed_cpu([*QCAR, "optimize", "--method", method, "--limit", args.limit,
                                          "--quiet", "--out", str(out)])
                doc = json.loads((out / "optimum.json").read_text())
                if r.returncode != 1 or doc["status"] != "infeasible":
                    raise SystemExit(f"{method}: expected an infeasible run (exit 1), got exit "
                                     f"{r.returncode}, status {doc['status']}: {r.stderr.strip()}")
                times[method].append((wall, cpu))
                last[method] = doc
    print(f"qcar optimize --limit {args.limit} (default scenario), median of {args.runs} runs")
    print("| method | wall (s) | CPU (s) | goal |")
    print("|---|---|---|---|")
    for method, ts in times.items():
        wall = statistics.median(t[0] for t in ts)
        cpu = statistics.median(t[1] for t in ts)
        goal = f"<= {GOAL_S:g} s: {'met' if wall <= GOAL_S else 'NOT met'}" if method == "collocation" else ""
        print(f"| {method} | {wall:.2f} | {cpu:.2f} | {goal} |")
    for method, doc in last.items():
        print(f"{method}: {doc['status']}: {doc['message']}")
        record = {k: v for k, v in doc["infeasibility"].items() if k != "design"}
        print(f"  infeasibility: {json.dumps(record)}")
    print(machine_line())


if __name__ == "__main__":
    main()
