"""The status rule of a verified design: ``optimal``, ``infeasible`` or ``failed``, and why.

One rule for every design the exact simulator verifies: the optimum of ``qcar optimize``
(:func:`optimizer.optimization.driver.verify_batch`), its load cases, judged over every
case at once (:mod:`.multicase`), and every point of the three front methods
(:mod:`optimizer.pareto`). :func:`classify` reads the exact measures against the limits;
:func:`verdict` adds the comparison with the nominal design and the stationary
statistic's long simulations (:func:`long_checks`). The messages name what found the
design (:data:`OPTIMUM_OF`), so that no caller rewrites them.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from qcar.models.validity import LIFT_OFF

from ..formulation.problem import DesignProblem
from ..solvers.solution import Solution
from .result import TOLERANCE

INFEASIBLE_STATUSES = ("Infeasible_Problem_Detected", "Restoration_Failed", "Local_Infeasibility")


#: What a status message calls the optimum of each method (``the SLSQP optimum violates ...``).
OPTIMUM_OF = {"collocation": "collocation", "shooting": "SLSQP", "lyapunov": "Lyapunov"}


def classify(converged: bool, solver_status: str, resim: dict[str, float],
             limits: dict[str, float], tolerance: float = TOLERANCE,
             optimum: str = "collocation", found: str = "converged",
             lift_off_modelled: bool = False) -> tuple[str, str]:
    """Status and message of a solve from its re-simulated constraint values.

    ``optimal`` only when the solver converged and every limit holds on exact
    re-simulation within ``tolerance`` (relative); ``infeasible`` when the
    solver reports infeasibility or stopped with a limit violated; ``failed``
    otherwise. Never optimistic. A design whose tyre lifts off (one-sided
    unloading ratio ``lift_off`` = max f / W >= 1) is never ``optimal``, whatever
    the limits. ``optimum`` names what found the design in the message of a
    converged design over a limit (``the collocation optimum violates ...``;
    :data:`OPTIMUM_OF`), and ``found`` how a verified design was found (``converged``; a
    front point of NSGA-II: the best design of its archive), so that no caller rewrites
    the message. With ``lift_off_modelled`` (``tire_lift_off = 1``) a lift-off is the
    model's own, not a failure.
    """
    excess = {c: resim[c] / lim - 1.0 for c, lim in limits.items()}
    violated = [c for c, e in excess.items() if e > tolerance]
    # with tire_lift_off = 1 the tyre may leave the road: the model holds there (airborne_time)
    lift = None if lift_off_modelled else resim.get("lift_off")
    if converged and not violated and lift is not None and lift >= LIFT_OFF:
        return "failed", (f"the tyre lifts off the road (unloading ratio max f/W {lift:.3g} >= 1) on "
                          "exact re-simulation: the linear model is not valid there, and lift-off is "
                          "a hard limit; choose a smoother road or a lower speed")
    if converged and not violated:
        return "optimal", f"{found}; the re-simulated design meets every limit"
    if converged:
        return "failed", (f"the {optimum} optimum violates " + ", ".join(
            f"{c} by {100 * excess[c]:.2f}%" for c in violated) +
            " on exact re-simulation; refine the grid (--grid-rate) or tighten that limit")
    if any(s in solver_status for s in INFEASIBLE_STATUSES) or violated:
        names = violated or [c for c, e in excess.items() if e > 0] or list(limits)
        return "infeasible", ("no design within the bounds meets the limits on " + ", ".join(names) +
                              f" (solver: {solver_status}); loosen those limits or widen --bounds")
    return "failed", (f"the solver stopped with '{solver_status}'; try wider --bounds, looser "
                      "--limit values or another --grid-rate")


def verdict(solution: Solution, measured: Mapping[str, float], limits: Mapping[str, float],
            tolerance: float = TOLERANCE, optimum: str = "collocation", found: str = "converged", *,
            objective: float | None = None, nominal: Mapping[str, float] | None = None,
            nominal_objective: float | None = None,
            checks: Sequence[tuple[str | None, Mapping[str, Any] | None]] = (),
            lift_off_modelled: bool = False) -> tuple[str, str]:
    """The status and message of one verified design: the one status rule of ``qcar
    optimize``, its load cases and every front point.

    :func:`classify` on the exact measures; then, with ``nominal`` (the nominal design's
    measures, ``qcar optimize``), a converged design worse than a feasible nominal design
    (``objective`` against ``nominal_objective``) is ``failed``; then, with ``checks`` (the
    stationary statistic's long simulations, :func:`long_checks`, named by load case or
    None), an optimum whose long simulation disagrees is ``failed``
    (:func:`long_check_failure`). ``lift_off_modelled``: as :func:`classify`.
    """
    status, msg = classify(solution.success, solution.status, dict(measured), dict(limits), tolerance,
                           optimum, found, lift_off_modelled)
    if nominal is not None:
        nominal_ok = all(nominal[c] <= v * (1 + tolerance) for c, v in limits.items())
        if status == "optimal" and nominal_ok and objective > nominal_objective * (1 + 1e-9):
            # a converged local optimum worse than a feasible start is not a success
            status, msg = "failed", "the solver converged to a design worse than nominal"
        elif status == "optimal" and not nominal_ok:
            # limits tighter than the nominal design's own values: the optimum may cost comfort
            msg += " (the nominal design does not meet these limits, so the optimum may be worse than it)"
    failure = long_check_failure(checks) if status == "optimal" else None
    if failure is not None:
        status, msg = "failed", failure
    return status, msg


def long_checks(problem: DesignProblem, designs: Sequence[Mapping[str, float]]) -> list[dict[str, Any]]:
    """The stationary statistic's long simulation of the nominal design and each design, in
    one batch (:func:`optimizer.formulation.statistic.simulation_check`): per design, the
    check of (nominal, design), ``ok`` when both agree with their Lyapunov values."""
    from ..formulation.statistic import row_ok, simulation_check

    check = simulation_check(problem.model, [problem.base, *(problem.params_for(d) for d in designs)],
                             problem.scenario)
    nominal, rows = check["designs"][0], check["designs"][1:]
    return [{**check, "ok": row_ok(nominal, check["tolerance"]) and row_ok(row, check["tolerance"]),
             "designs": [nominal, row]} for row in rows]


def long_check_failure(checks: Sequence[tuple[str | None, Mapping[str, Any] | None]]) -> str | None:
    """Why an optimum fails its long simulations (None: every one agrees): the largest
    difference from a Lyapunov value, and the load cases (their names) that disagree."""
    bad = [(name, c) for name, c in checks if c is not None and not c["ok"]]
    if not bad:
        return None
    worst, key, rel = max(((c, k, v["rel_error"]) for _, c in bad
                           for d in c["designs"] for k, v in d.items()), key=lambda t: t[2])
    where = "" if bad[0][0] is None else " in " + ", ".join(str(name) for name, _ in bad)
    return (f"the long simulation ({worst['duration_s']:.0f} s, one road period) differs from the "
            f"Lyapunov value of {key} by {100 * rel:.2f}% (tolerance {100 * worst['tolerance']:g}%)"
            f"{where}: the road's band (nmin, nmax) is too narrow for the stationary idealisation; "
            "use the default band or --statistic record")
