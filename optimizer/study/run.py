"""Running a study end to end: outputs folder, cases, report files."""
from __future__ import annotations

import hashlib
import json
import os
import time
from pathlib import Path
from typing import Any

from ..execution.executor import Executor
from ..formulation.errors import UsageError
from . import report
from .cases import CaseFile, columns, finalise, run_cases
from .config import Study


def source_record(study: Study) -> dict[str, Any]:
    """Which file the study came from: ``{"source": {"file": absolute path, "sha256": hash
    of its bytes}}``, recorded in ``study.json`` so that a folder knows its owner."""
    path = Path(study.path)
    try:
        digest = hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError:
        digest = None
    return {"source": {"file": str(path.resolve()), "sha256": digest}}


def _recorded(study: Study, executor: Executor | None, counts: dict | None, status: str,
              extra: dict | None = None) -> dict[str, Any]:
    from ..outputs.output import versions

    doc: dict[str, Any] = {"study": study.resolved(), "file": str(study.path),
                           **source_record(study), "status": status, "notes": report.notes(study)}
    if counts is not None:
        doc["counts"] = counts
    doc.update(extra or {})
    doc["versions"] = versions()
    return doc


def _old_record(out: Path) -> dict[str, Any] | None:
    """The study.json already in ``out`` (None if there is none; {} if unreadable)."""
    path = out / "study.json"
    if not path.is_file():
        return None
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError, RecursionError):  # RecursionError: arrays nested too deep to decode
        return {}
    return doc if isinstance(doc, dict) else {}


def _owner(old: dict[str, Any]) -> str:
    src = old.get("source") or {}
    return str(src.get("file") or old.get("file") or "an unknown study file")


#: The statuses a study.json can record.
_STATUSES = ("running", "interrupted", "complete", "incomplete")


def _is_record(old: dict[str, Any]) -> bool:
    """``old`` is a study.json as qcar writes it: the resolved study, its source and a status."""
    src = old.get("source")
    return (isinstance(old.get("study"), dict) and isinstance(src, dict)
            and isinstance(src.get("file"), str) and old.get("status") in _STATUSES)


def _same_source(old: dict[str, Any], study: Study) -> bool:
    """The folder's study is ``study``: the same file (perhaps edited), or a file with
    the same bytes."""
    src = old.get("source")
    if not isinstance(src, dict):
        return False
    mine = source_record(study)["source"]
    return src.get("file") == mine["file"] or (src.get("sha256") is not None
                                               and src.get("sha256") == mine["sha256"])


def check_folder(study: Study, out: Path, resume: bool, overwrite: bool) -> None:
    """May this run use ``out``? :class:`UsageError` (exit 2, nothing written) if not.

    A missing or empty folder is always fine, and ``--overwrite`` may replace any
    folder. Otherwise a folder is this study's only if it holds a valid study.json of
    this study (:func:`check_resume`); ``--resume`` continues it, and anything else
    (another study's folder, an optimize or simulate result, a damaged study.json)
    exits 2.
    """
    if resume and overwrite:
        raise UsageError("--resume continues the study in the folder and --overwrite replaces it; "
                         "give one of them")
    if not out.is_dir() or not any(out.iterdir()):
        return
    if overwrite:
        src = Path(os.path.realpath(source_record(study)["source"]["file"]))
        if Path(os.path.realpath(out)) in src.parents:  # replaced whole: the study file would go too
            raise UsageError(f"--overwrite: {out} holds the study file {src}, which replacing the "
                             "folder would delete; use another --out")
        curve = Path(os.path.realpath(study.curve_file)) if study.curve_file else None
        if curve is not None and Path(os.path.realpath(out)) in curve.parents:
            raise UsageError(f"--overwrite: {out} holds the damper curve {curve}, which replacing the "
                             "folder would delete; use another --out")
        return
    old = _old_record(out)
    if old is None:
        if resume:
            raise UsageError(f"--resume: {out} holds no study (no study.json), so it is not this "
                             "study's folder; use another --out, or --overwrite to replace it")
        raise UsageError(f"--out {out} is not empty; use --overwrite to replace it (or another --out)")
    if not _is_record(old):
        raise UsageError(f"{out}/study.json is not a qcar study record (unreadable or incomplete); "
                         "use another --out, or --overwrite to replace the folder")
    if not _same_source(old, study):
        raise UsageError(f"{out} belongs to another study ({_owner(old)}); use another --out, "
                         "or --overwrite to replace it")
    if resume:
        check_resume(study, out)
        return
    raise UsageError(f"{out} holds the results of study {study.name} (status "
                     f"{old.get('status', 'unknown')}); use --resume to continue it or "
                     "--overwrite to replace it")


def check_resume(study: Study, out: Path) -> None:
    """``--resume`` must continue the same study: a valid study.json of this study's file
    (or of a file with the same bytes) whose resolved study is this one, and a
    ``cases.csv`` with this study's columns (checked before anything is written)."""
    old = _old_record(out)
    if not old or not _is_record(old) or not _same_source(old, study):
        raise UsageError(f"--resume: {out} does not hold this study's study.json; use another --out "
                         "or run without --resume")
    if old["study"] != json.loads(json.dumps(study.resolved())):
        raise UsageError(f"--resume: {out} holds results of a different study "
                         f"(its study.json differs); use another --out or run without --resume")
    CaseFile(out / "cases.csv", columns(study)).read()
    for entry in sorted(out.iterdir()):  # the files a study rewrites in place must be files
        name = entry.name
        ours = name in ("study.json", "report.html", "report.md") or (
            name.startswith(("plot_", "table_")) and name.endswith((".png", ".csv")))
        if ours and not (entry.is_symlink() or entry.is_file()):
            raise UsageError(f"--resume: {entry} is not a file, and the study writes its result there; "
                             "use another --out or --overwrite")


def run_study(study: Study, out: str | Path | None = None, jobs: int | None = None,
              scheduler: str | None = None, resume: bool = False, quiet: bool = False,
              overwrite: bool = False) -> dict[str, Any]:
    """Run ``study`` into ``out`` (default ``results/<name>``); returns study.json's content.

    The folder is locked for the whole run (a second run on it is an error).
    A fresh run writes into it as cases finish, so that ``resume`` can
    continue a killed run; with ``overwrite`` an existing folder stays intact
    until the new one is complete and is then replaced whole. A pareto study
    is written at the end, in one commit.
    """
    from ..outputs.output import OutputDir, check_out

    target = check_out(out if out is not None else Path("results") / study.name, overwrite=True)
    if study.kind == "pareto":  # one NLP, two warm-started chains: see optimizer/pareto.py
        from .pareto import run_study as run_pareto

        if scheduler:
            raise UsageError("a pareto study runs on this machine (two warm-started chains of one "
                             "NLP); --scheduler does not apply, --jobs does")
        if resume:
            raise UsageError("a pareto study has no cases to resume (one front, written at the "
                             "end); run it again without --resume")
        check_folder(study, target, resume, overwrite)
        with OutputDir(target, overwrite=True) as od:
            check_folder(study, target, resume, overwrite)  # again, under the lock
            return run_pareto(study, od, quiet=quiet, jobs=jobs, record=source_record(study))
    check_folder(study, target, resume, overwrite)
    with OutputDir(target, overwrite=True, stage=False) as folder:
        check_folder(study, target, resume, overwrite)  # again, under the lock
        if overwrite and target.is_dir() and any(target.iterdir()):
            folder.begin_stage()  # the old folder stays intact until this one is complete
        else:
            folder.probe_in_place()  # written in place: bad input if it cannot be, before any case
        return _run_cases_into(study, folder, jobs, scheduler, resume, quiet)


def _run_cases_into(study: Study, folder, jobs, scheduler, resume: bool, quiet: bool) -> dict[str, Any]:
    import signal

    from ..outputs.output import follow_umask, write_json

    work, target = folder.path(""), folder.target
    executor = Executor(jobs, scheduler)  # connects to Dask before anything is written
    try:
        if not work.exists():
            work.mkdir(parents=True)
            follow_umask(work, directory=True)
        write_json(work / "study.json", _recorded(study, executor, None, "running"))
        t0 = time.perf_counter()
        try:
            counts = run_cases(study, work, executor, resume=resume, quiet=quiet)
            wall = time.perf_counter() - t0
            doc, extra = _finish(study, work, executor, counts)
            # the commit: study.json says complete (in place), or the staged folder is swapped in
            folder.commit(lambda: write_json(work / "study.json", doc))
        except KeyboardInterrupt:
            if work == target and not folder.committed:  # the finished rows stay for --resume
                old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})  # say it whole
                try:
                    write_json(work / "study.json", _recorded(study, executor, None, "interrupted"))
                finally:
                    signal.pthread_sigmask(signal.SIG_SETMASK, old)
            raise
    finally:
        executor.close()
    doc = dict(doc, counts={**doc["counts"], **counts})  # the console's, with resume bookkeeping
    doc["tables_text"] = extra.get("tables_text", "")
    doc["out"] = str(target)
    doc["wall_s"] = wall
    doc["executor"] = executor.describe()
    return doc


def _finish(study: Study, work: Path, executor: Executor,
            counts: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """Sort cases.csv, write the tables, plots and reports; return study.json's document
    (not yet written) and the extras for the console.

    study.json's counts are those of the folder, never of this session: how many rows
    were resumed or run now (``counts["resumed"]``, ``counts["run"]``) is printed, not
    recorded, so that a resumed study's files are the bytes of an uninterrupted run.
    """
    from ..outputs import runreport

    rows = finalise(study, work)
    counts["rows"] = len(rows)
    counts["failed"] = sum(1 for r in rows if r.get("error"))
    counts["infeasible"] = sum(1 for r in rows if r.get("status") == "infeasible")
    files = ["cases.csv", "study.json"]
    extra: dict[str, Any] = {}
    if study.kind == "variation":
        tables = report.variation_tables(study, rows)
        files += report.write_tables(tables, work)
        extra["tables"] = tables
        extra["tables_text"] = report.format_tables(study, tables)
    files += report.write_plots(study, rows, work)
    extra["summary"] = report.summary(study, rows)
    extra["summary_left_out"] = report.left_out(study, rows)
    extra["warnings"] = warning_counts(rows)
    extra["files"] = files
    status = "complete" if len(rows) == len(study.cases) else "incomplete"
    recorded = {k: v for k, v in counts.items() if k not in ("resumed", "run")}
    doc = _recorded(study, executor, recorded, status, extra)
    tables_text = doc.pop("tables_text", None)
    figures = [(f, f.removesuffix(".png").replace("_", " ")) for f in files if f.endswith(".png")]
    doc["files"] = files + runreport.write(runreport.Folder(work), f"qcar study {study.name}",
                                           runreport.study_blocks(doc, runreport.Folder(work), figures))
    return doc, {"tables_text": tables_text or ""}


def warning_counts(rows: list[dict[str, str]]) -> dict[str, int]:
    """How many cases carry each validity warning code (``cases.csv`` column ``warnings``)."""
    counts: dict[str, int] = {}
    for row in rows:
        for code in filter(None, (row.get("warnings") or "").split(";")):
            counts[code] = counts.get(code, 0) + 1
    return dict(sorted(counts.items()))
