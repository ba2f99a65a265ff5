"""Running a study: vectorised batches, local processes or Dask, resumable CSV.

Cases that share a scenario are grouped, in case order, into batches of at
most ``study.batch`` designs; one batch is one task and one call of
:func:`models.metrics.evaluate` on arrays of parameters. The batches depend
only on the study file, never on ``--jobs`` or the scheduler, so every way of
running a study computes the same numbers.

``cases.csv`` is appended (and flushed) as batches finish, so an interrupted
run keeps every finished row; ``--resume`` reruns the batches that still have
missing cases and writes only those rows. On completion the file is rewritten
sorted by case id, with a fixed float format: the same file gives the same
bytes.
"""
from __future__ import annotations

import csv
import io
import os
import sys
import threading
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from qcar.models.metrics import METRIC_COLUMNS, STATIONARY_COLUMNS, element_columns, metric_rows
from qcar.models.parameters import NONLINEAR_UNITS

from ..execution.executor import Executor
from ..execution.process import check_interrupt
from ..formulation.errors import UsageError
from ..outputs.writers import fmt
from ..solvers.solution import is_active
from .config import SCENARIO_FIELDS, Study

#: ``cases.csv`` columns of a study with a control law: ``metrics.json``'s ``control`` section
#: flattened (``control_force_rms`` N, ``control_force_peak`` N, ``control_power_mean`` W,
#: ``control_energy_supplied_J``, ``control_energy_net_J`` J, ``control_saturation_fraction``);
#: empty for a passive case.
CONTROL_COLUMNS = tuple(f"control_{k}" for k in ("force_rms", "force_peak", "power_mean", "energy_supplied_J",
                                                 "energy_net_J", "saturation_fraction"))

__all__ = ["CONTROL_COLUMNS", "METRIC_COLUMNS", "STATIONARY_COLUMNS", "Executor", "fmt", "metric_rows"]


def columns(study: Study) -> list[str]:
    """The header of ``cases.csv`` for ``study``."""
    cols = ["case_id"]
    if study.kind == "variation":
        cols.append("varied")
    cols += list(study.fields)
    if study.kind == "optimize":
        opt = study.optimize
        cols += ["status", "objective", "objective_nominal", "objective_optimal"]
        cols += [f"opt_{d}" for d in opt["design"]]
        cols += ["rel_error", "constraints_ok", "iterations"]
        if opt.get("validate"):  # the optimum on unseen road seeds (qcar optimize --validate)
            cols += ["validation_improvement_mean_pct", "validation_improvement_min_pct",
                     "validation_improvement_max_pct", "validation_seeds_exceeding"]
        if opt.get("scenarios"):
            cols.append("worst_case")
            for i in range(1, len(opt["scenarios"]) + 1):
                cols += [f"scenario_{i}_objective_nominal", f"scenario_{i}_objective_optimal",
                         f"scenario_{i}_active"]
    cols += list(METRIC_COLUMNS)
    car = {**study.parameters, **{k: 0.0 for k in study.fields}}  # the elements the cases' car has
    nonlinear = any(k in NONLINEAR_UNITS for k in car)
    cols += list(element_columns(car))
    if not nonlinear and any(c.scenario["road"].strip().lower().startswith("iso8608") for c in study.cases):
        cols += list(STATIONARY_COLUMNS)  # a nonlinear car has no stationary (Lyapunov) values
    if study.controlled:
        cols += list(CONTROL_COLUMNS)
    cols += ["warnings", "error"]
    return cols


# --------------------------------------------------------------------------- tasks
@dataclass
class Task:
    """One batch: cases sharing one scenario."""

    index: int
    kind: str
    model: str
    scenario: dict[str, Any]
    case_ids: list[int]
    params: list[dict[str, float]]
    fields: list[dict[str, Any]]
    labels: list[str]
    optimize: dict[str, Any] | None = None
    spec: Any = None  # the study's ProblemSpec (optimize studies)


def make_tasks(study: Study) -> list[Task]:
    """Group cases by scenario (first-appearance order) and cut into batches."""
    groups: dict[tuple, list] = {}
    for c in study.cases:
        key = (*(c.scenario[k] for k in SCENARIO_FIELDS), c.params.get("control"))  # one law a batch
        groups.setdefault(key, []).append(c)
    size = 1 if study.kind == "optimize" else study.batch
    tasks: list[Task] = []
    for cases in groups.values():
        for lo in range(0, len(cases), size):
            part = cases[lo:lo + size]
            tasks.append(Task(len(tasks), study.kind, study.model, dict(part[0].scenario),
                              [c.case_id for c in part], [c.params for c in part],
                              [c.fields for c in part], [c.label for c in part], study.optimize,
                              study.spec))
    return tasks


#: Each thread's simulation output buffers, reused from batch to batch (a fresh batch's
#: pages cost a quarter of its CPU time in page faults); a worker thread's own, since a
#: Dask worker runs tasks in threads.
_LOCAL = threading.local()


def _workspace():
    """The calling thread's :class:`models.linear.Workspace` (made on first use)."""
    from qcar.models.linear import Workspace

    if not hasattr(_LOCAL, "workspace"):
        _LOCAL.workspace = Workspace()
    return _LOCAL.workspace


def _metrics_rows(model, params: list[dict], scenario) -> list[dict[str, Any]]:
    """Flattened metrics of many designs on one scenario, one vectorised call."""
    from qcar.models.metrics import evaluate

    law = params[0].get("control", "passive")  # a batch shares its control law (make_tasks)
    params = [{k: v for k, v in p.items() if k != "control"} for p in params]
    if law != "passive":
        return _controlled_rows(model, params, scenario, law)
    names = list(dict.fromkeys(k for p in params for k in p))
    if len(params) > 1 and any(len(p) != len(names) for p in params):
        # an element some cases have and others not (a varied gap, its nominal case without):
        # cars of different equations, one at a time
        return [row for p in params for row in _metrics_rows(model, [p], scenario)]
    shared = ("damper_curve", "tire_lift_off")  # the elements a car has: the study's, every case's
    arrays = {k: (params[0][k] if k in shared else np.array([p[k] for p in params], float)) for k in names}
    m = evaluate(model, arrays, scenario, workspace=_workspace())
    masses = {k: arrays[k] for k in model.masses}
    return _with_warnings(metric_rows(m, model.static_wheel_load(masses)), scenario)


def _controlled_rows(model, params: list[dict], scenario, law: str) -> list[dict[str, Any]]:
    """Metrics of designs under one control law, one exact simulation (models.nonlinear), with
    the law's ``control_*`` columns; no stationary values (the passive car's are not theirs)."""
    from qcar.models.metrics import batch_metrics, control_document
    from qcar.models.nonlinear import simulate

    names = list(dict.fromkeys(k for p in params for k in p))
    if len(params) > 1 and any(len(p) != len(names) for p in params):
        return [row for p in params for row in _controlled_rows(model, [p], scenario, law)]
    shared = ("damper_curve", "tire_lift_off")
    arrays = {k: (params[0][k] if k in shared else np.array([p[k] for p in params], float)) for k in names}
    sim = simulate(model, arrays, scenario, control=law)
    rows = metric_rows(batch_metrics(sim), sim.static_load)
    for i, row in enumerate(rows):
        doc = control_document(sim, i)
        row.update({c: doc[c.removeprefix("control_")] for c in CONTROL_COLUMNS})
    return _with_warnings(rows, scenario)


def _with_warnings(rows: list[dict[str, Any]], scenario) -> list[dict[str, Any]]:
    """``rows`` with their ``warnings`` column: the codes of every validity finding
    (e.g. ``tyre_lift_off;road_aliasing``), empty when valid."""
    from qcar.models import validity

    sampled = validity.sampling(scenario)
    for row in rows:
        row["warnings"] = validity.column(sampled + validity.physical(row))
    return rows


def _error_text(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {' '.join(str(exc).split())}"


def run_task(task: Task) -> list[tuple[int, dict[str, Any]]]:
    """Evaluate one batch; returns ``(case_id, values)`` per case, errors as values.

    A batch that fails is retried case by case, so one bad case is one error row.
    """
    from qcar.models.scenario import Scenario
    from qcar.models.vehicle import get_model

    model = get_model(task.model)
    scenario = Scenario(**task.scenario)
    if task.kind == "optimize":
        return [(cid, _optimize_case(task.spec, p, scenario, task.optimize))
                for cid, p in zip(task.case_ids, task.params)]
    try:
        rows = _metrics_rows(model, task.params, scenario)
    except Exception:
        check_interrupt()  # an error a Ctrl-C caused is no failed case: it is not a row
        rows = []
        for p in task.params:
            try:
                rows.append(_metrics_rows(model, [p], scenario)[0])
            except Exception as exc:
                check_interrupt()
                rows.append({"error": _error_text(exc)})
    return list(zip(task.case_ids, rows))


def _optimize_case(spec, params: dict, scenario, opt: dict) -> dict[str, Any]:
    """One optimisation of the study's ``spec`` over the case's ``params`` and ``scenario``,
    as ``qcar optimize`` runs it; its metrics come from the verification's own simulation
    of the optimum (nothing is simulated again)."""
    from dataclasses import replace

    from qcar.models.metrics import simulation_metrics

    from ..formulation.problem import resolve
    from ..optimization.driver import optimize
    from ..outputs.writers import optimum_document

    try:
        params = dict(params)
        design = params.pop("design", None)  # a varied design (a [[vary]] of design)
        case_spec = replace(spec, parameters=params, scenario=scenario)
        if design is not None:
            case_spec = replace(case_spec, design=design)
        prob = resolve(case_spec)
        res = optimize(prob, method=prob.spec.method,
                       validate=opt.get("validate", 0) if prob.road.random else 0)
        doc = optimum_document(res)
        row: dict[str, Any] = {"status": doc["status"]}
        obj = doc["objective"]
        row.update(objective=obj["name"], objective_nominal=obj["nominal"], objective_optimal=obj["optimal"])
        for d in opt["design"]:
            row[f"opt_{d}"] = res.values.get(d) if res.ok else None
        val = res.validation if res.ok else None
        if val and "improvement_pct" in val:
            gain = val["improvement_pct"]
            row.update(validation_improvement_mean_pct=gain["mean"],
                       validation_improvement_min_pct=gain["min"], validation_improvement_max_pct=gain["max"],
                       validation_seeds_exceeding=val["seeds_exceeding_limit_nominal_met"])
        row["rel_error"] = doc["verification"]["rel_error"]
        row["constraints_ok"] = doc["verification"]["constraints_ok"]
        row["iterations"] = res.iterations
        for i, case in enumerate(doc.get("scenarios") or [], 1):
            row[f"scenario_{i}_objective_nominal"] = case["objective"]["nominal"]
            row[f"scenario_{i}_objective_optimal"] = case["objective"]["optimal"]
            row[f"scenario_{i}_active"] = " ".join(
                c["name"] for c in case["constraints"]
                if c["optimal"] is not None and is_active(c["optimal"], c["limit"]))
        if doc.get("worst_case"):
            row["worst_case"] = doc["worst_case"]
        if res.ok:
            sim = res.simulation  # the worst case's record, with load cases
            # a nonlinear car has no stationary (Lyapunov) values
            metrics = simulation_metrics(sim, stationary=not prob.nonlinear)
            row.update(_with_warnings(metric_rows(metrics, sim.static_load),
                                      sim.scenario)[0])
        return row
    except Exception as exc:
        check_interrupt()  # a solve that a Ctrl-C broke is no failed case: it is not a row
        return {"error": _error_text(exc)}


# --------------------------------------------------------------------------- CSV
class CaseFile:
    """``cases.csv``: appended as batches finish, finalised sorted by case id."""

    def __init__(self, path: Path, header: list[str]) -> None:
        self.path = Path(path)
        self.header = header

    def line(self, case_id: int, fields: dict, label: str, values: dict) -> list[str]:
        """The cells of one row."""
        row = {"case_id": case_id, "varied": label, **fields, **values}
        return [fmt(row.get(c)) for c in self.header]

    @staticmethod
    def text(rows: Iterable[list[str]]) -> str:
        r"""CSV text of ``rows`` (``\n`` line ends)."""
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerows(rows)
        return buf.getvalue()

    def read(self) -> dict[int, list[str]]:
        """Complete rows already in the file (a torn last line is dropped)."""
        if not os.path.lexists(self.path):
            return {}
        if not self.path.is_file():  # a folder or a FIFO where the rows belong: not this study's
            raise UsageError(f"{self.path} is not a file; use another --out or run without --resume")
        try:
            text = self.path.read_text()
        except (OSError, UnicodeDecodeError) as exc:
            raise UsageError(f"{self.path} cannot be read ({exc}); use another --out or run "
                             "without --resume") from None
        if not text.endswith("\n"):
            text = text[:text.rfind("\n") + 1]
        lines = list(csv.reader(io.StringIO(text)))
        if not lines:
            return {}
        if lines[0] != self.header:
            raise UsageError(f"{self.path}: its columns are not this study's; "
                             "use another --out or run without --resume")
        done: dict[int, list[str]] = {}
        for cells in lines[1:]:
            if len(cells) != len(self.header):
                continue
            try:
                cid = int(cells[0])
            except ValueError:
                continue
            done.setdefault(cid, cells)
        return done

    def start(self, rows: dict[int, list[str]]) -> None:
        """(Re)write the file atomically with the header and ``rows``."""
        from ..outputs.output import write_text

        write_text(self.path, self.text([self.header] + [rows[k] for k in sorted(rows)]))

    def append(self, rows: list[list[str]]) -> None:
        """Append finished rows and push them to the OS (they survive a kill)."""
        with open(self.path, "a", newline="") as f:
            f.write(self.text(rows))
            f.flush()
            os.fsync(f.fileno())


def run_cases(study: Study, out: Path, executor: Executor, resume: bool = False,
              quiet: bool = False) -> dict[str, Any]:
    """Run the study's missing cases into ``out/cases.csv``; returns counts."""
    from tqdm import tqdm

    from ..execution.progress import on_terminal

    header = columns(study)
    cf = CaseFile(out / "cases.csv", header)
    existing = cf.read() if resume else {}
    valid = {c.case_id for c in study.cases}
    existing = {k: v for k, v in existing.items() if k in valid}
    cf.start(existing)  # drops a torn line; a fresh run starts from the header
    tasks = make_tasks(study)
    pending = [t for t in tasks if any(cid not in existing for cid in t.case_ids)]
    todo = sum(1 for t in pending for cid in t.case_ids if cid not in existing)
    by_id = {c.case_id: c for c in study.cases}
    # failed: rows with an error; infeasible: optimizations that ended infeasible (resumed rows too)
    status_at = header.index("status") if "status" in header else None
    infeasible = sum(status_at is not None and cells[status_at] == "infeasible"
                     for cells in existing.values())
    counts = {"cases": len(study.cases), "resumed": len(existing), "run": 0, "failed": 0,
              "infeasible": infeasible, "lost": 0}
    bar = tqdm(total=todo, desc=study.name, unit="case", file=sys.stderr,
               disable=not on_terminal(quiet), dynamic_ncols=True, smoothing=0.1)

    def done(task: Task, result, error) -> None:
        if result is None:
            counts["lost"] += sum(1 for cid in task.case_ids if cid not in existing)
            bar.write(f"qcar study: batch {task.index} lost ({_error_text(error)}); "
                      "its cases are missing, run again with --resume", file=sys.stderr)
            return
        rows = []
        for cid, values in result:
            if cid in existing:
                continue
            c = by_id[cid]
            rows.append(cf.line(cid, c.fields, c.label, values))
            counts["run"] += 1
            counts["failed"] += bool(values.get("error"))
            counts["infeasible"] += values.get("status") == "infeasible"
        cf.append(rows)
        bar.update(len(rows))

    try:
        executor.run(run_task, pending, done)
    finally:
        bar.close()
    return counts


def finalise(study: Study, out: Path) -> list[dict[str, str]]:
    """Rewrite ``cases.csv`` sorted by case id; return its rows as dicts of strings."""
    cf = CaseFile(out / "cases.csv", columns(study))
    rows = cf.read()
    cf.start(rows)
    return [dict(zip(cf.header, rows[k])) for k in sorted(rows)]
