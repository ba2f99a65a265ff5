"""Validation of a record optimum on random roads it was not tuned on.

A ``record`` optimum is tuned to one finite record of one road seed. Here the
nominal and the optimal design are simulated on K further seeds of the same
road class (same speed, duration, band and sampling), disjoint from the
training seeds: the next K whole numbers above the largest training seed.
Every objective term and constraint is measured on each seed exactly as on
the training record (:func:`optimizer.formulation.objectives.measure_simulation`).
"""
from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import replace
from typing import Any

from ..formulation.objectives import measure_simulation, objective_value
from ..formulation.spec import DEFAULT_SEEDS as DEFAULT_SEEDS
from ..formulation.spec import MAX_SEEDS as MAX_SEEDS
from ..formulation.spec import check_seed_count, seed_count

#: The unseen mean gain is "much smaller" below this fraction of the training gain.
WARN_FRACTION = 0.5

# the rule of --validate belongs to the problem's spec (checked by ProblemSpec.validate)
check_count = check_seed_count
seeds = seed_count


def unseen_seeds(training: Iterable[int], count: int) -> list[int]:
    """``count`` seeds above every training seed (disjoint from them)."""
    top = max(training)
    return [top + 1 + i for i in range(count)]


def validate(problem, values: Mapping[str, float], count: int,
             training_improvement_pct: float) -> dict[str, Any]:
    """Objective and constraints of nominal and optimum on ``count`` unseen seeds.

    Parameters
    ----------
    problem : DesignProblem
        A record problem on an ISO 8608 road.
    values : mapping
        The optimal design variables (SI).
    count : int
        Number of unseen seeds (>= 1).
    training_improvement_pct : float
        The objective's improvement on the training record (%), for the warning.

    Returns
    -------
    dict
        ``seeds``, ``per_seed`` (seed, nominal and optimal objective and
        constraint values, improvement_pct, ``exceeded``: limits the optimum
        breaks that the nominal met, ``raised``: constraints the optimum made
        worse than nominal), ``improvement_pct`` {mean, min, max},
        ``training_improvement_pct``, ``seeds_exceeding_limit_nominal_met``,
        ``seeds_raising_a_constraint`` and ``warning`` (None, or a plain sentence).
    """
    import numpy as np
    from qcar.models.linear import simulate_seeds
    from qcar.models.nonlinear import is_nonlinear, simulate

    seeds = unseen_seeds([problem.scenario.seed], count)
    names = sorted({n for n, _ in problem.objective} | set(problem.limits))
    arrays = problem.batch_params([{}, values])
    signals = ("seat_acc", "seat_defl", "susp_defl", "tire_force")
    if is_nonlinear(arrays) or not problem.control.passive:  # the event-located stepper: a run per seed
        law = {} if problem.control.passive else {"control": problem.control}
        sims = [(simulate(problem.model, arrays, replace(problem.scenario, seed=s), outputs=signals,
                          **law), 0) for s in seeds]
    else:  # one batch: nominal and optimum on every seed (rows 2 i, 2 i + 1), a run per seed's numbers
        batch = simulate_seeds(problem.model, arrays, problem.scenario, seeds, outputs=signals)
        sims = [(batch, 2 * i) for i in range(len(seeds))]
    per_seed, gains = [], []
    for seed, (sim, row) in zip(seeds, sims):
        nom, opt = (measure_simulation(sim, names, index=row + j) for j in (0, 1))
        f_nom, f_opt = objective_value(problem.objective, nom), objective_value(problem.objective, opt)
        gain = 100.0 * (1.0 - f_opt / f_nom) if f_nom else 0.0
        gains.append(gain)
        per_seed.append({
            "seed": seed,
            "nominal": {"objective": f_nom, **{c: nom[c] for c in problem.limits}},
            "optimal": {"objective": f_opt, **{c: opt[c] for c in problem.limits}},
            "improvement_pct": gain,
            "exceeded": [c for c, lim in problem.limits.items() if opt[c] > lim >= nom[c]],
            "raised": [c for c in problem.limits if opt[c] > nom[c]],
        })
    exceeding = sum(1 for s in per_seed if s["exceeded"])
    mean = float(np.mean(gains))
    warning = None
    if training_improvement_pct > 0 and mean < WARN_FRACTION * training_improvement_pct:
        warning = (f"the optimum gains {training_improvement_pct:.1f}% on the training record but "
                   f"only {mean:.1f}% on average on {count} unseen seeds: it is tuned to that record. "
                   "Use --statistic stationary or a longer --duration for a design that carries over")
    return {"seeds": seeds, "training_seeds": [problem.scenario.seed],
            "per_seed": per_seed,
            "improvement_pct": {"mean": mean, "min": float(min(gains)), "max": float(max(gains))},
            "training_improvement_pct": training_improvement_pct,
            "seeds_exceeding_limit_nominal_met": exceeding,
            "seeds_raising_a_constraint": sum(1 for s in per_seed if s["raised"]),
            "warning": warning}


def _pct(x: float) -> str:
    """``x`` % with one decimal; a change too small for it with one significant digit, never -0.0%."""
    if abs(x) < 5e-5:
        return "0.0%"
    return f"{x:.1g}%" if round(x, 1) == 0 else f"{x:.1f}%"


def summary_line(v: Mapping[str, Any]) -> str:
    """The console line of a validation record: the gains (its findings are :func:`warning_lines`)."""
    n = len(v["seeds"])
    g = v["improvement_pct"]
    return (f"validation on {n} unseen seeds ({v['seeds'][0]}-{v['seeds'][-1]}): improvement mean "
            f"{_pct(g['mean'])} (min {_pct(g['min'])}, max {_pct(g['max'])}; training record "
            f"{_pct(v['training_improvement_pct'])}); the optimum exceeds a limit the nominal met on "
            f"{v['seeds_exceeding_limit_nominal_met']} of {n} seeds and raises a constraint above "
            f"the nominal's own value on {v['seeds_raising_a_constraint']} of {n}")


def warning_lines(v: Mapping[str, Any]) -> list[str]:
    """The findings of a validation record that a user must not miss, one sentence each: the
    record's ``warning``, and the seeds on which the optimum breaks a limit the nominal met or
    raises a constrained measure above the nominal's own value (none when there are none)."""
    n = len(v["seeds"])
    out = [v["warning"]] if v.get("warning") else []
    if v.get("seeds_exceeding_limit_nominal_met"):
        out.append(f"on {v['seeds_exceeding_limit_nominal_met']} of {n} unseen seeds the optimum exceeds a "
                   "limit that the nominal design met (optimum.json: validation.per_seed.exceeded)")
    if v.get("seeds_raising_a_constraint"):
        out.append(f"on {v['seeds_raising_a_constraint']} of {n} unseen seeds the optimum raises a "
                   "constrained measure above the nominal's own value (validation.per_seed.raised)")
    return out
