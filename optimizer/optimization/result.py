"""What one optimisation gives: a solution checked by the exact simulator
(:class:`VerifiedResult`) and the run that found it (:class:`OptimizationRun`, what
``optimum.json`` is written from).

Types only, below the writers: :mod:`..outputs.writers` reads them without the driver.
The Python API's :class:`qcar.OptimizationResult` is the ``optimum.json`` document of one.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from qcar.models.linear import Simulation

from ..formulation.problem import DesignProblem
from ..solvers.solution import Solution

#: Relative excess over a limit accepted on exact re-simulation. The peak limits
#: are razor-sharp (0.12 % of slack in the tyre-load limit moved the default
#: optimum by 1.3 %), so only a strict tolerance gives an honest answer.
TOLERANCE = 0.001


@dataclass
class VerifiedResult:
    """A solution checked by the exact simulator, with the simulation it ran.

    Attributes
    ----------
    problem : DesignProblem
        The problem, with the limits the solution was held to.
    solution : Solution
        What the method returned.
    status, message : str
        ``optimal``, ``infeasible`` or ``failed`` and why (:func:`classify`).
    resim : dict
        Every objective and constraint measure of the design, re-simulated.
    solver_values : dict
        The same measures as the method saw them, where it has them.
    objective_resim : float
        The (weighted) objective, re-simulated.
    active : dict
        Per constraint, whether it binds (within 0.1 %).
    simulation : Simulation
        The design's exact simulation of the scenario's record, every output
        signal: the files are written from it, nothing simulates the design
        again (under the stationary statistic the verification's measures are
        the numpy Lyapunov values; this record is for the files).
        ``None`` when the caller measured the design in a batch of its own
        (:func:`verify_batch` with ``resim``).
    tolerance : float
        The relative excess over a limit that was accepted.
    limits : dict
        The limits the design was held to (the problem's, or a front point's own).
    margins : dict
        Per limit, ``1 - value / limit`` on re-simulation (:func:`optimizer.solvers.backoff.margins`).
    metrics : dict
        The design's flattened record metrics, when its simulation was a batch of
        :func:`verify_batch` (the fronts' files); else empty.
    simulation_check : dict or None
        The stationary statistic's long simulation of the nominal design and this one
        (:func:`optimizer.formulation.statistic.simulation_check`), when it was run.
    """

    problem: DesignProblem
    solution: Solution
    status: str
    message: str
    resim: dict[str, float]             # objective terms and constraints, exact simulator
    solver_values: dict[str, float]     # the same as the method saw them
    objective_resim: float
    active: dict[str, bool]
    simulation: Simulation | None = field(repr=False)
    tolerance: float = TOLERANCE
    limits: dict[str, float] = field(default_factory=dict)
    margins: dict[str, float] = field(default_factory=dict)
    metrics: dict[str, float] = field(default_factory=dict, repr=False)
    simulation_check: dict[str, Any] | None = field(default=None, repr=False)

    @property
    def ok(self) -> bool:
        """True only for status ``optimal``."""
        return self.status == "optimal"

    @property
    def values(self) -> dict[str, float]:
        """The design parameters (SI)."""
        return dict(self.solution.values)

    @property
    def objective_solver(self) -> float:
        """The objective as the method saw it."""
        return float(self.solution.objective)

    @property
    def iterations(self) -> int:
        """Solver iterations."""
        return int(self.solution.iterations)

    @property
    def solver_status(self) -> str:
        """The solver's own status text."""
        return self.solution.status


@dataclass
class OptimizationRun(VerifiedResult):
    """A verified result and what ``optimum.json`` records of the method that found it.

    Every field below ``nlp_variables`` is None where the run has no such thing (the
    files then leave the key out): ``optimum.json``'s ``solver`` section records
    ``grid``, ``nlp_constraints``, ``simulations``, ``backoff_rounds``, ``backoff``,
    ``nlp_limits``, ``result_from`` and ``global_search`` (key ``global``);
    ``timings.json`` records ``solve_s`` and ``global_s``.

    Attributes
    ----------
    grid : dict or None
        The collocation grid (:meth:`optimizer.solvers.methods.Collocation.grid_record`).
    nlp_constraints : int or None
        Constraints of the NLP.
    simulations : int or None
        Designs simulated by the shooting method (or the global phase) itself.
    backoff_rounds : int or None
        Back-off rounds of the local solve (:mod:`optimizer.solvers.backoff`); 0 for a method
        on the exact simulator; None under the stationary statistic.
    backoff : list of dict or None
        Each back-off round's NLP limits, excess and iterations.
    nlp_limits : dict or None
        The limits the NLP saw in its last solve (calibrated, backed off).
    result_from : str or None
        What found the reported design: the method, ``start``, ``global phase (shooting)``.
    global_search : dict or None
        The global phase's record (no wall time,
        :meth:`optimizer.solvers.globalsearch.GlobalSearch.describe`).
    solve_s, global_s : float or None
        Wall times of the local solves and of the global phase (s).
    start : dict or None
        Of a ``--start`` design: its exact ``objective`` and ``max_excess``.
    validation : dict or None
        The unseen-seed validation (:mod:`optimizer.optimization.validation`).
    infeasibility : dict or None
        The infeasibility search's record (:func:`infeasibility_search`).
    cases, worst_case, aggregate : list, str, dict or None
        Load cases (:mod:`optimizer.optimization.multicase`): every case's values, the worst
        case, the aggregate.
    transcription : object or None
        The NLP that was solved (collocation, Lyapunov, load cases), for inspection.
    control : dict or None
        A controlled car's ``control`` section of ``optimum.json`` (the active bound:
        :func:`optimizer.optimization.bound.control_record`); None for a passive car.
    actuator_force : ndarray or None
        The actuator force (N) at every sample of the scenario's grid, lead-in included
        (``actuator_force.csv``): what the exact re-simulation was driven by.
    """

    method: str = ""
    wall_s: float = 0.0
    build_s: float = 0.0
    nlp_variables: int = 0
    grid: dict[str, Any] | None = None
    nlp_constraints: int | None = None
    simulations: int | None = None
    backoff_rounds: int | None = None
    backoff: list[dict[str, Any]] | None = None
    nlp_limits: dict[str, float] | None = None
    result_from: str | None = None
    global_search: dict[str, Any] | None = None
    solve_s: float | None = None
    global_s: float | None = None
    start: dict[str, float] | None = None
    validation: dict[str, Any] | None = None
    infeasibility: dict[str, Any] | None = None
    cases: list[dict[str, Any]] | None = None
    worst_case: str | None = None
    aggregate: dict[str, Any] | None = None
    transcription: Any = field(default=None, repr=False)
    control: dict[str, Any] | None = None
    actuator_force: Any = field(default=None, repr=False)
