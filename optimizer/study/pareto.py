"""A ``kind = "pareto"`` study: one front, written as ``qcar pareto`` writes it."""
from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from ..collocation import Grid
from ..output import versions, write_json
from ..pareto.sweep import compute, default_jobs
from ..pareto.writers import progress_bar, summary_lines, write
from ..problem import resolve
from ..spec import ProblemSpec


def run_study(study, out, quiet: bool = False, jobs: int | None = None) -> dict[str, Any]:
    """Run a ``kind = "pareto"`` study into the folder ``out`` (checked by the caller).

    Writes the same ``pareto.csv``, ``pareto.json`` and ``pareto.png`` as
    ``qcar pareto``, plus ``study.json``; returns study.json's content with
    the keys ``qcar study`` prints.
    """
    out = Path(out)
    opt, par = study.optimize, study.pareto
    prob = resolve(ProblemSpec(model=study.model, parameters=dict(study.overrides),
                               scenario=dict(study.scenario), objective=opt["objective"],
                               design=tuple(opt["design"]), bounds=dict(opt["bounds"]),
                               limits=dict(opt["limits"])))
    grid = Grid(intervals_per_s=float(par.get("intervals_per_s", Grid.intervals_per_s)),
                degree=int(par.get("degree", Grid.degree)))
    rng = tuple(par["range"]) if par.get("range") else None
    n = par["points"]
    bar, tick = progress_bar(n + (0 if rng else 2), study.name, quiet)
    t0 = time.perf_counter()
    try:
        front = compute(prob, par["tradeoff"], n, rng, grid, progress=tick, jobs=jobs)
    finally:
        bar.close()
    wall = time.perf_counter() - t0
    write(front, out, versions())
    ok = sum(p.ok for p in front.points)
    doc: dict[str, Any] = {
        "study": study.resolved(), "file": str(study.path),
        "status": "complete" if ok == n else "incomplete",
        "notes": [f"{len(front.front)} of {n} points on the non-dominated front; "
                  f"{n - ok} infeasible or failed"],
        "counts": {"cases": n, "resumed": 0, "run": n, "failed": n - ok, "lost": 0, "rows": n},
        "files": ["pareto.csv", "pareto.json", "pareto.png", "study.json"],
    }
    doc["versions"] = versions()
    write_json(out / "study.json", doc)
    doc.update(out=str(out), wall_s=wall,
               executor=f"{jobs or default_jobs()} process(es), one NLP, two warm-started chains",
               summary={}, tables_text="\n".join(summary_lines(front)))
    return doc
