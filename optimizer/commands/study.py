"""``qcar study FILE.toml``: run a study file (see studies/README.md)."""
from __future__ import annotations

import argparse

DESCRIPTION = (
    "Run a study file (TOML): kind = variation | grid | sample | optimize. Writes "
    "DIR/cases.csv (one row per case: case_id, the varied fields, metrics.json flattened as "
    "section_field, SI units; an error column for failed cases), DIR/study.json (the resolved "
    "study, notes and versions), plot_<field>.png per varied field and, for a variation, "
    "table_<field>.csv in the paper's layout. DIR is results/<name>/ unless --out. "
    "Rows are written as cases finish; --resume runs only the missing ones."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``qcar study``."""
    p.add_argument("file", metavar="FILE.toml", help="the study file (format: studies/README.md)")
    p.add_argument("--out", metavar="DIR", default=None,
                   help="output folder (default results/<name>/ from the file)")
    p.add_argument("--jobs", metavar="N", type=int, default=None,
                   help="local worker processes (default: all cores)")
    p.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="run on an existing Dask distributed cluster, e.g. tcp://host:8786")
    p.add_argument("--resume", action="store_true",
                   help="keep the finished rows in DIR/cases.csv and run only the missing cases")
    p.add_argument("--overwrite", action="store_true",
                   help="replace the results in DIR (they stay intact until the new run is "
                        "complete; then the whole folder is swapped)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    """Run ``qcar study``."""
    import sys

    from ..formulation.options import check_jobs
    from ..study import load_study, run_study

    check_jobs(args.jobs)
    study = load_study(args.file)
    doc = run_study(study, out=args.out, jobs=args.jobs, scheduler=args.scheduler,
                    resume=args.resume, quiet=args.quiet, overwrite=args.overwrite)
    c = doc["counts"]
    print(f"study {study.name} ({study.kind}, {study.model}): {c['rows']}/{c['cases']} cases"
          + (f", {c['resumed']} resumed" if c["resumed"] else "")
          + (f", {c['failed']} failed" if c["failed"] else "")
          + (f", {c['infeasible']} infeasible" if c.get("infeasible") else "")
          + f" in {doc['wall_s']:.1f} s on {doc['executor']}")
    if doc.get("tables_text"):
        print(doc["tables_text"].rstrip())
    left = doc.get("summary_left_out") or []
    if doc.get("summary"):
        print(f"summary over {c['rows'] - len(left)} of {c['rows']} cases"
              + ("; left out: " + "; ".join(f"{x['case']}: {x['reason']}" for x in left) if left else ""))
    for name, s in doc.get("summary", {}).items():
        print(f"  {name:<22s} mean {s['mean']:11.5g}  min {s['min']:11.5g}  max {s['max']:11.5g} {s['unit']}")
    if left:
        sys.stderr.write(f"qcar study: warning: {len(left)} of {c['rows']} cases left out of the summary: "
                         + "; ".join(f"{x['case']}: {x['reason']}" for x in left) + "\n")
    for note in doc.get("notes", []):
        print(f"note: {note}")
    for code, n in doc.get("warnings", {}).items():
        sys.stderr.write(f"qcar study: warning: {n} of {c['rows']} cases: {code.replace('_', ' ')} "
                         "(see the warnings column of cases.csv)\n")
    if c["lost"]:
        print(f"{c['lost']} case(s) were lost with a worker; run again with --resume")
    print(f"wrote {doc['out']}/{', '.join(doc['files'])}")
    return 0 if c["rows"] == c["cases"] else 1
