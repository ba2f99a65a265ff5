"""Solution methods behind one protocol (:class:`Method`): ``guess``, ``solve``, ``measure``,
``warm`` and ``record``.

A method is built once for a :class:`optimizer.formulation.problem.DesignProblem` and then
solved as often as needed, with other limits (a Pareto sweep, a back-off
loop) and other starts (a warm start from an earlier solution, a design from
a global phase). The driver (:mod:`optimizer.optimization.driver`) verifies what it
returns; nothing here simulates for verification.

* :class:`Collocation`: direct collocation (:mod:`optimizer.solvers.collocation`), IPOPT.
* :class:`Shooting`: SLSQP over the exact simulator (:mod:`optimizer.solvers.shooting`),
  the independent reference.
* :class:`Lyapunov`: the stationary statistic's symbolic Lyapunov NLP
  (:mod:`optimizer.solvers.lyapunov`), IPOPT.

A new method implements :class:`Method`, adds its name to
:data:`optimizer.formulation.spec.METHODS` and its class to :data:`METHODS` here.
"""
from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from ..execution.process import check_interrupt, deferred
from ..formulation.errors import SolverFailure
from ..formulation.problem import DesignProblem
from .collocation import IPOPT_OPTIONS, Grid, Transcription
from .shooting import Shooting as _SLSQP
from .solution import Solution, converged


@dataclass(frozen=True)
class Guess:
    """A start built from a design by :meth:`Method.guess`: the design, and the method's
    own point there (collocation: the decision vector of its trajectory; None for a
    method that starts from the design itself). A solve from a guess starts near it
    (collocation: with :data:`optimizer.solvers.collocation.STARTED_OPTIONS`)."""

    design: dict[str, float]
    point: np.ndarray | None = field(default=None, repr=False)


#: A start: None (the nominal design), an earlier :class:`Solution` (a warm start
#: where the method can use one, :meth:`Method.warm`), a :class:`Guess`, a design
#: ``{name: value}`` (SI), or the method's own point (a :attr:`Guess.point`, solved from
#: as it is: an NLP's primal vector, without the guess's started options).
Start = Solution | Guess | Mapping[str, float] | np.ndarray | None


@dataclass(frozen=True)
class MethodRecord:
    """What ``optimum.json``'s ``solver`` section records of a method (no wall times);
    None where the method has no such thing.

    Attributes
    ----------
    grid : dict or None
        The collocation grid (:meth:`Collocation.grid_record`).
    nlp_constraints : int or None
        Constraints of the NLP (collocation, Lyapunov).
    simulations : int or None
        Designs the method simulated itself, gradients included (shooting).
    nlp : object or None
        The NLP the method solves (collocation's transcription, the Lyapunov NLP), for
        inspection; never written.
    """

    grid: dict[str, Any] | None = None
    nlp_constraints: int | None = None
    simulations: int | None = None
    nlp: Any = field(default=None, repr=False, compare=False)


@runtime_checkable
class Method(Protocol):
    """What the driver and the sweeps need of a method (every class of :data:`METHODS`).

    Attributes
    ----------
    name : str
        The method's name (:data:`optimizer.formulation.spec.METHODS`).
    problem : DesignProblem
        The problem it was built for.
    build_s : float
        Wall time of its build (the NLP's), 0 for none.
    nlp_variables : int
        Size of its decision vector.
    exact : bool
        Whether its measures are the exact verifier's (shooting, the Lyapunov NLP):
        then a solve needs no calibration of its limits and no back-off.
    """

    name: str
    problem: DesignProblem
    build_s: float
    nlp_variables: int
    exact: bool

    def limits(self) -> dict[str, float]:
        """The limits to hold the problem to with this method (its defaults resolved)."""

    def guess(self, values: Mapping[str, float]) -> Guess:
        """A start of :meth:`solve` at the design ``values`` (SI, clipped to the bounds)."""

    def solve(self, limits: Mapping[str, float], start: Start = None) -> Solution:
        """Minimise the objective under ``limits`` from ``start``."""

    def measure(self, start: Start = None) -> dict[str, float]:
        """The method's own values of every measure at ``start`` (None: the nominal design):
        what :func:`optimizer.optimization.driver.calibrated_limits` compares with the exact ones."""

    def warm(self, solution: Solution) -> Start:
        """The start of the next solve from an earlier ``solution`` of this method (primal
        and dual where the method keeps them): a back-off round, a sweep's next point."""

    def record(self) -> MethodRecord:
        """What ``optimum.json``'s ``solver`` section records of the method (no wall times)."""


def ipopt_options(method: str = "collocation") -> dict[str, Any]:
    """The IPOPT options of every solve of ``method`` (``collocation`` or
    ``lyapunov``), as recorded in result files."""
    if method == "lyapunov":
        from .lyapunov import IPOPT_OPTIONS as options
    else:
        options = IPOPT_OPTIONS
    return {k.removeprefix("ipopt."): v for k, v in options.items() if k.startswith("ipopt.")}


def minimise_limit(tr, problem: DesignProblem, limits: Mapping[str, float],
                   name: str) -> tuple[float, Guess, dict]:
    """The smallest value of constraint ``name`` that the other limits and the bounds
    allow, on the NLP ``tr`` (a collocation transcription or the Lyapunov NLP): the
    same NLP with that limit made a variable ``E`` and minimised (epigraph form).
    Returns ``(value, the design there and the NLP's primal point, {status, iterations,
    wall_s})``.

    Raises
    ------
    SolverFailure
        If that solve does not converge.
    """
    import casadi as ca

    names = tr.peak_names + tr.rms_names
    j = names.index(name)
    scale = max(problem.nominal[name], 1e-12)
    nlp = tr.nlp
    w, par = nlp["x"], nlp["p"]
    g_of = ca.Function("g_of", [w, par], [nlp["g"]])
    e = type(w).sym("E")  # MX for collocation, SX for the stationary NLP
    par_e = ca.vertcat(*[e * scale if i == j else par[i] for i in range(par.numel())])
    solver = ca.nlpsol("colloc_epigraph", "ipopt",
                       {"x": ca.vertcat(w, e), "f": e, "g": g_of(w, par_e), "p": par},
                       dict(getattr(tr, "ipopt_options", IPOPT_OPTIONS)))
    e0 = tr.measure(tr.w_nominal)[name] / scale * 1.001
    t0 = time.perf_counter()
    with deferred():  # no CasADi warning for a Ctrl-C: it is raised once IPOPT returns
        res = solver(x0=np.append(tr.w_nominal, e0), lbx=np.append(tr.lbw, 1e-6),
                     ubx=np.append(tr.ubw, np.inf), lbg=tr.lbg, ubg=tr.ubg,
                     p=tr.limit_vector(dict(limits)))
    check_interrupt()  # Ctrl-C inside IPOPT is an interrupt, not a failed solve
    st = solver.stats()
    x = np.asarray(res["x"]).reshape(-1)
    info = {"status": str(st.get("return_status")), "iterations": int(st.get("iter_count", -1)),
            "wall_s": time.perf_counter() - t0}
    if not converged("ipopt", st.get("return_status")):
        raise SolverFailure(
            f"cannot find the tightest feasible {name} limit (solver: {info['status']}); "
            "the other limits may be infeasible within the bounds: loosen them, widen --bounds "
            "or give --range LO:HI")
    point = x[:-1]
    theta = tr.theta_of(point)
    design = {n: float(theta[i] * tr.scale_p[i]) for i, n in enumerate(problem.design)}
    return float(x[-1] * scale), Guess(design, point), info


class Collocation:
    """Direct collocation: the NLP built once (:class:`optimizer.solvers.collocation.Transcription`)."""

    name = "collocation"
    exact = False  # its peaks are read at the collocation points: calibrated and backed off

    def __init__(self, problem: DesignProblem, grid: Grid | None = None, progress=None,
                 started: bool = False, warm: bool = False) -> None:
        """Build the NLP and the IPOPT solver of its first solve: the started one when
        ``started`` (the first solve starts from a good design), else the cold one; with
        ``warm`` also the warm-start solver (a sweep's chains: built once, before worker
        processes fork, so that they share it)."""
        self.problem = problem
        self.transcription = Transcription(problem, grid, progress, "started" if started else "cold")
        self.build_s = self.transcription.build_s
        self.nlp_variables = int(self.transcription.nlp_variables)
        if warm:
            self.transcription.prepare("warm")

    def limits(self) -> dict[str, float]:
        """The problem's exact limits: the collocation's bias at a peak is corrected by
        calibration and back-off (:mod:`optimizer.solvers.backoff`), not by loosening them."""
        return dict(self.problem.limits)

    def solve(self, limits: Mapping[str, float], start: Start = None) -> Solution:
        """One IPOPT solve; a :class:`Solution` with multipliers starts warm (primal and dual),
        a design (or another method's solution) from its own trajectory with
        :data:`optimizer.solvers.collocation.STARTED_OPTIONS`."""
        tr = self.transcription
        if isinstance(start, Guess):  # a design's trajectory, IPOPT kept near it
            return tr.solve(dict(limits), start=self._point(start))
        if isinstance(start, Solution) and start.w is not None and start.lam_x is not None:
            return tr.solve(dict(limits), start.w, start.lam_x, start.lam_g)
        if isinstance(start, Solution):  # another method's design: IPOPT kept near it
            return tr.solve(dict(limits), start=tr.guess(start.values))
        if isinstance(start, np.ndarray):  # a decision vector of this transcription
            return tr.solve(dict(limits), start)
        if start is not None:  # a design: its trajectory, IPOPT kept near it
            return tr.solve(dict(limits), start=tr.guess(dict(start)))
        return tr.solve(dict(limits))

    def minimise_limit(self, limits: Mapping[str, float], name: str) -> tuple[float, Guess, dict]:
        """The smallest feasible value of constraint ``name`` (:func:`minimise_limit`)."""
        return minimise_limit(self.transcription, self.problem, limits, name)

    def guess(self, values: Mapping[str, float]) -> Guess:
        """The design's decision vector and collocation trajectory (:meth:`Transcription.guess`)."""
        return Guess(dict(values), self.transcription.guess(dict(values)))

    def warm(self, solution: Solution) -> Start:
        """The solution itself: its primal point and multipliers start the next solve."""
        return solution

    def measure(self, start: Start = None) -> dict[str, float]:
        """The collocation's values of every measure at ``start``: a guess, a decision
        vector, or the nominal design (None)."""
        tr = self.transcription
        if isinstance(start, Guess):
            start = self._point(start)
        return tr.measure(tr.w_nominal if start is None else start)

    def _point(self, guess: Guess) -> np.ndarray:
        """The decision vector of ``guess`` (built from its design if it has none)."""
        return self.transcription.guess(guess.design) if guess.point is None else guess.point

    def grid_record(self) -> dict[str, Any]:
        """The grid, as result files record it."""
        tr = self.transcription
        return {"intervals_per_s": tr.grid.intervals_per_s, "degree": tr.grid.degree,
                "scheme": "radau", "intervals": tr.k, "lead_in_intervals": tr.k_lead}

    def record(self) -> MethodRecord:
        """Grid and NLP size (the IPOPT options are :func:`ipopt_options`)."""
        return MethodRecord(grid=self.grid_record(), nlp_constraints=int(self.transcription.nlp_constraints),
                            nlp=self.transcription)


class Shooting:
    """SLSQP over the exact simulator, central-difference gradients (the reference)."""

    name = "shooting"
    exact = True  # it solves on the exact simulator itself

    def __init__(self, problem: DesignProblem, grid: Grid | None = None, progress=None) -> None:
        self.problem = problem
        self.build_s = 0.0
        self.nlp_variables = len(problem.design)
        self._slsqp = _SLSQP(problem)
        self._progress = progress

    def limits(self) -> dict[str, float]:
        """The problem's limits, as they are (the simulator is the verifier's own)."""
        return dict(self.problem.limits)

    def guess(self, values: Mapping[str, float]) -> Guess:
        """The design itself: SLSQP starts there."""
        return Guess(dict(values))

    def warm(self, solution: Solution) -> Start:
        """The solution's design (SLSQP keeps no multipliers between runs)."""
        return dict(solution.values)

    def measure(self, start: Start = None) -> dict[str, float]:
        """The exact measures at ``start`` (None: the nominal design): the verifier's own."""
        if isinstance(start, Guess):
            start = start.design
        values = start.values if isinstance(start, Solution) else (dict(start) if start else {})
        return self.problem.evaluate(values)

    def solve(self, limits: Mapping[str, float], start: Start = None) -> Solution:
        """One SLSQP run from ``start`` (a guess, a solution's design, a design, or nominal)."""
        if isinstance(start, Guess):
            start = start.design
        values = start.values if isinstance(start, Solution) else (dict(start) if start else None)
        return self._slsqp.solve(dict(limits), values, progress=self._progress)

    def record(self) -> MethodRecord:
        """Designs simulated by the method (gradients included)."""
        return MethodRecord(simulations=self._slsqp.evaluations)


class Lyapunov:
    """The stationary statistic's NLP: the covariance's Lyapunov equation as equalities
    (:class:`optimizer.solvers.lyapunov.LyapunovNLP`), built once."""

    name = "lyapunov"
    exact = True  # the covariance's Lyapunov equation, solved exactly

    def __init__(self, problem: DesignProblem, grid: Grid | None = None, progress=None) -> None:
        from .lyapunov import LyapunovNLP  # deferred: only stationary problems need it

        self.problem = problem
        self.nlp = LyapunovNLP(problem)
        self.build_s = self.nlp.build_s
        self.nlp_variables = int(self.nlp.nlp_variables)

    def limits(self) -> dict[str, float]:
        """The problem's limits (K sigma or sigma), as they are: the NLP is exact."""
        return dict(self.problem.limits)

    def solve(self, limits: Mapping[str, float], start: Start = None) -> Solution:
        """One IPOPT solve from an earlier solution's point, a guess, a design, or the nominal design."""
        if isinstance(start, Guess):
            start = start.design
        if isinstance(start, Solution) and start.w is not None:
            return self.nlp.solve(dict(limits), start.w)
        if isinstance(start, np.ndarray):
            return self.nlp.solve(dict(limits), start)
        values = start.values if isinstance(start, Solution) else (dict(start) if start else None)
        return self.nlp.solve(dict(limits), start=values)

    def minimise_limit(self, limits: Mapping[str, float], name: str) -> tuple[float, Guess, dict]:
        """The smallest feasible value of constraint ``name`` (:func:`minimise_limit`)."""
        return minimise_limit(self.nlp, self.problem, limits, name)

    def guess(self, values: Mapping[str, float]) -> Guess:
        """The design: the NLP starts from it (:meth:`LyapunovNLP.solve`'s ``start``)."""
        return Guess(dict(values))

    def warm(self, solution: Solution) -> Start:
        """The solution itself: its primal point starts the next solve."""
        return solution

    def measure(self, start: Start = None) -> dict[str, float]:
        """The NLP's values of every measure at ``start``: a decision vector, or the
        nominal design (None); a guess is measured exactly (:meth:`DesignProblem.evaluate`)."""
        if isinstance(start, Guess):
            return self.problem.evaluate(start.design)
        return self.nlp.measure(self.nlp.w_nominal if start is None else start)

    def grid_record(self) -> None:
        """No grid: the stationary NLP has no time axis."""
        return None

    def record(self) -> MethodRecord:
        """NLP size (the IPOPT options are :func:`ipopt_options`)."""
        return MethodRecord(nlp_constraints=int(self.nlp.nlp_constraints), nlp=self.nlp)


def grid_of(keys: Mapping[str, Any]) -> Grid:
    """The collocation :class:`Grid` of a validated spec's ``grid`` table (defaults where it is silent)."""
    return Grid(intervals_per_s=keys.get("intervals_per_s", Grid.intervals_per_s),
                degree=keys.get("degree", Grid.degree))


#: Methods by name (the names are :data:`optimizer.formulation.spec.METHODS`); each implements
#: :class:`Method`.
METHODS: dict[str, type] = {"collocation": Collocation, "shooting": Shooting, "lyapunov": Lyapunov}


def make_method(name: str, problem: DesignProblem, grid: Grid | None = None, progress=None,
                started: bool = False, warm: bool = False) -> Method:
    """Build method ``name`` for ``problem`` (the NLP, if any, is built here, once);
    ``progress(iteration, objective, infeasibility)`` is reported by its solver.
    ``started``: the first solve starts from a good design (collocation then builds
    that solver with its NLP, not the cold one); ``warm``: its solves will start warm
    from each other (a sweep's chains: collocation builds that solver now, once). ``name``
    is one of :data:`METHODS`, as :func:`optimizer.formulation.spec.solving_method` (the one
    check of a method name) returns it."""
    cls = METHODS[name]  # a name :func:`optimizer.formulation.spec.solving_method` returned
    if cls is Collocation:
        return Collocation(problem, grid, progress, started=started, warm=warm)
    return cls(problem, grid, progress)
