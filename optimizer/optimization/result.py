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
        ``optimal``, ``infeasible`` or ``failed`` and why (:func:`.driver.classify`).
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
    tolerance : float
        The relative excess over a limit that was accepted.
    """

    problem: DesignProblem
    solution: Solution
    status: str
    message: str
    resim: dict[str, float]             # objective terms and constraints, exact simulator
    solver_values: dict[str, float]     # the same as the method saw them
    objective_resim: float
    active: dict[str, bool]
    simulation: Simulation = field(repr=False)
    tolerance: float = TOLERANCE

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
    """A verified result and what ``optimum.json`` records of the method that found it
    (:func:`optimizer.optimization.driver.optimize` returns one)."""

    method: str = ""
    wall_s: float = 0.0
    build_s: float = 0.0
    nlp_variables: int = 0
    extra: dict[str, Any] = field(default_factory=dict)
