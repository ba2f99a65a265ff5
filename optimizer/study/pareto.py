"""A ``kind = "pareto"`` study: one front, written as ``qcar pareto`` writes it."""
from __future__ import annotations

import time
from typing import Any

from ..formulation.problem import resolve
from ..outputs.output import versions
from ..pareto.methods import compute_front
from ..pareto.sweep import default_jobs
from ..pareto.writers import progress_bar, summary_lines, write
from ..solvers.collocation import Grid


def run_study(study, out, quiet: bool = False, jobs: int | None = None,
              record: dict[str, Any] | None = None) -> dict[str, Any]:
    """Run a ``kind = "pareto"`` study into ``out``, an open
    :class:`optimizer.outputs.output.OutputDir` (or a folder path).

    Writes the same ``pareto.csv``, ``pareto.json`` and ``pareto.png`` as
    ``qcar pareto``, plus ``study.json`` (with the keys of ``record``: the
    study's source file and hash), all in one commit; returns study.json's
    content with the keys ``qcar study`` prints.
    """
    par = study.pareto
    prob = resolve(study.spec)
    grid = Grid(intervals_per_s=float(par.get("intervals_per_s", Grid.intervals_per_s)),
                degree=int(par.get("degree", Grid.degree)))
    rng = tuple(par["range"]) if par.get("range") else None
    n = par["points"]
    bar, tick = progress_bar(n + (0 if rng else 2), study.name, quiet)
    t0 = time.perf_counter()
    try:
        front = compute_front(prob, par["tradeoff"], n, rng, par.get("method"), grid, progress=tick,
                              jobs=jobs, grid_given="intervals_per_s" in par or "degree" in par)
    finally:
        bar.close()
    wall = time.perf_counter() - t0
    ok = sum(p.ok for p in front.points)
    doc: dict[str, Any] = {
        "study": study.resolved(), "file": str(study.path), **(record or {}),
        "status": "complete" if ok == n else "incomplete",
        "notes": [f"{len(front.front)} of {n} points on the non-dominated front; "
                  f"{n - ok} infeasible or failed"],
        "counts": {"cases": n, "resumed": 0, "run": n, "failed": n - ok, "lost": 0, "rows": n},
        "files": ["pareto.csv", "pareto.json", "pareto.png", "report.html", "report.md", "study.json"],
    }
    doc["versions"] = versions()
    target = write(front, out, versions(), extra={"study.json": doc})
    doc.update(out=str(target), wall_s=wall,
               executor=f"{jobs or default_jobs()} process(es), " + {
                   "shooting": "SLSQP on the exact simulator, batched solves",
                   "nsga2": "NSGA-II in one process"}.get(front.method, "one NLP, two warm-started chains"),
               summary={}, tables_text="\n".join(summary_lines(front)))
    return doc
