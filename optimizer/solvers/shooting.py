"""Reference method: SLSQP over the exact simulator (single shooting).

Each objective or constraint evaluation simulates the design with the exact
LTI stepper of :mod:`models`; gradients are central differences, with the
base design and all perturbed designs simulated in one vectorised batch.
It is slower than collocation but shares no code with the transcription,
which makes it an independent cross-check of the optimum.
"""
from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from ..formulation.objectives import CONSTRAINTS, OBJECTIVES, counted
from ..formulation.problem import DesignProblem
from . import lockstep
from .solution import Solution, converged, descended, no_descent

#: Restarts of SLSQP from a point it returned with a re-checked exit mode (8), at most.
RECHECKS = 2


def slsqp(run: Callable[[np.ndarray], Any], x0: np.ndarray,
          merit: Callable[[np.ndarray], tuple[float, float]], rechecks: int = RECHECKS
          ) -> tuple[Any, bool, int]:
    """SLSQP from ``x0`` judged by the status rule (:func:`optimizer.solvers.solution.converged`).

    An exit mode of :data:`optimizer.solvers.solution.SLSQP_RECHECKED` is re-checked by a
    restart from the returned point (a fresh quasi-Newton estimate): a feasible
    point where the restart finds no descent (:func:`optimizer.solvers.solution.no_descent`)
    is accepted; a descent (:func:`optimizer.solvers.solution.descended`) carries on from
    the restart's result, which is judged the same way; anything else (a stop with
    the constraints violated that the restart cannot improve) is not accepted.

    Parameters
    ----------
    run : callable
        ``run(x) -> OptimizeResult``: one SLSQP solve from ``x``.
    x0 : ndarray
        The start.
    merit : callable
        ``merit(x) -> (objective, violation)``: a point's objective and largest
        constraint violation (scaled, >= 0).
    rechecks : int
        Restarts at most.

    Returns
    -------
    (result, converged, iterations)
        The last result, whether it converged by the rule, and the iterations of
        every solve.
    """
    res = run(x0)
    iterations = int(res.nit)
    for k in range(rechecks + 1):
        again: list[Any] = []

        def recheck(res=res, again=again) -> bool:
            again.append(run(res.x))
            return no_descent(*merit(res.x), *merit(again[0].x))

        ok = converged("slsqp", int(res.status), recheck if k < rechecks else None)
        iterations += sum(int(a.nit) for a in again)
        if ok or not again or not descended(*merit(res.x), *merit(again[0].x)):
            return res, ok, iterations
        res = again[0]  # the restart went further down: judge where it ended
    return res, False, iterations

#: The shooting result is the one :class:`optimizer.solvers.solution.Solution` type.
ShootingSolution = Solution

_SIGNALS = ("seat_acc", "seat_defl", "susp_defl", "tire_force")


class Shooting:
    """SLSQP on scaled design variables ``theta = p / p_nominal``."""

    def __init__(self, problem: DesignProblem, step: float = 1e-4) -> None:
        self.problem = problem
        self.scale = np.array([problem.base[n] or 0.5 * sum(problem.bounds[n]) for n in problem.design])
        self.step = step
        self.u = problem.scenario.road_samples()
        self.names = tuple(dict.fromkeys([n for n, _ in problem.objective] + list(problem.limits)))
        self.f_nom = max(problem.objective_value(problem.nominal), 1e-300)
        self._cache: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}
        self.evaluations = 0
        self.limits = dict(problem.limits)
        # differences never step below a lower bound: a bound of 0 would be a negative damping
        self._lb = np.array([problem.bounds[n][0] for n in problem.design]) / self.scale

    def _simulate(self, thetas: np.ndarray):
        p = dict(self.problem.base)
        for i, n in enumerate(self.problem.design):
            p[n] = thetas[:, i] * self.scale[i]
        self.evaluations += thetas.shape[0]
        control = self.problem.control
        if control.passive:
            return lockstep.simulate(self.problem.model, p, self.problem.scenario, _SIGNALS, self.u)
        # the clipped law's force range [min(c_min v, c_max v), max(...)] is symmetric in c_min and
        # c_max: a difference step or an iterate across c_min = c_max is the same car with the two
        # swapped (the SLSQP constraint c_min <= c_max names the optimum's)
        lo, hi = np.minimum(p["c_min"], p["c_max"]), np.maximum(p["c_min"], p["c_max"])
        p["c_min"], p["c_max"] = lo, hi
        return lockstep.simulate(self.problem.model, p, self.problem.scenario, _SIGNALS, self.u,
                                 control=control)

    def _order(self) -> list[dict[str, Any]]:
        """SLSQP's linear constraint ``c_max - c_min >= 0`` (scaled by the box) when both are tuned."""
        d = self.problem.design
        if not ("c_min" in d and "c_max" in d):
            return []
        i, j = d.index("c_min"), d.index("c_max")
        span = max(self.problem.bounds["c_max"][1], 1.0)
        row = np.zeros(len(d))
        row[j], row[i] = self.scale[j] / span, -self.scale[i] / span
        return [{"type": "ineq", "fun": lambda x: np.array([row @ x]), "jac": lambda x: row[None, :]}]

    def measures_of(self, designs: np.ndarray) -> np.ndarray:
        """The exact measures (columns :attr:`names`) of a batch of designs, one row each:
        ``designs`` holds the design variables in SI, one design a row (one batched
        simulation, counted in :attr:`evaluations`)."""
        return self._measures(np.asarray(designs, float) / self.scale)

    def _measures(self, thetas: np.ndarray) -> np.ndarray:
        sim = self._simulate(thetas)
        table = {**OBJECTIVES, **CONSTRAINTS}
        out = np.empty((thetas.shape[0], len(self.names)))
        for j, name in enumerate(self.names):
            m = table[name]
            if m.count is not None:  # exact, from the located events
                out[:, j] = counted(sim, m)
                continue
            for i in range(thetas.shape[0]):
                out[i, j] = m.from_samples(sim.signals[m.signal][i], sim.scenario.dt,
                                           float(sim.static_load[i]))
        return out

    def _f_and_c(self, thetas: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Objective and constraints ``>= 0`` of each design: a peak limit is one
        constraint per sample (``1 - |s_k| / limit``, or ``1 - s_k / limit`` for a
        one-sided peak), which keeps them smooth."""
        sim = self._simulate(thetas)
        dt = sim.scenario.dt
        table = {**OBJECTIVES, **CONSTRAINTS}
        f = np.zeros(thetas.shape[0])
        for name, w in self.problem.objective:
            m = table[name]
            f += w * np.array([m.from_samples(sim.signals[m.signal][i], dt) for i in range(thetas.shape[0])])
        parts = []
        for c, lim in self.limits.items():
            m = CONSTRAINTS[c]
            if m.count is not None:  # airborne_time: the located events' total, smooth in the design
                parts.append((1.0 - counted(sim, m) / lim)[:, None])
                continue
            sig = sim.signals[m.signal] / (sim.static_load[:, None] if m.per_static_load else 1.0)
            if m.power == 0:
                # a one-sided peak (lift_off: max f / W) constrains +s only
                parts.append(1.0 - (sig if m.one_sided else np.abs(sig)) / lim)
            else:
                ms = np.array([m.from_samples(sig[i], dt) for i in range(thetas.shape[0])])
                parts.append((1.0 - (ms / lim) ** 2)[:, None])
        c = np.concatenate(parts, axis=1) if parts else np.zeros((thetas.shape[0], 0))
        return f / self.f_nom, c

    def _evaluate(self, theta: np.ndarray):
        key = theta.tobytes()
        if key not in self._cache:
            n = theta.size
            h = self.step * np.maximum(1.0, np.abs(theta))
            down = np.minimum(h, np.maximum(theta - self._lb, 0.0))  # one-sided at a lower bound
            pts = np.vstack([theta, theta + np.diag(h), theta - np.diag(down)])
            f, c = self._f_and_c(pts)
            df = (f[1:n + 1] - f[n + 1:]) / (h + down)
            dc = ((c[1:n + 1] - c[n + 1:]) / (h + down)[:, None]).T
            self._cache = {key: (f[0], df, c[0], dc)}
        return self._cache[key]

    def solve(self, limits: Mapping[str, float] | None = None, start: Mapping[str, float] | None = None,
              max_iter: int = 200, progress=None) -> Solution:
        """Run SLSQP under ``limits`` (default the problem's) from the design ``start``
        (tuned values, SI; default the nominal design).

        ``progress(iteration, objective, infeasibility)`` is called after every
        iteration when given (infeasibility: the largest per-sample violation).
        """
        t0 = time.perf_counter()
        if limits is not None:
            self.limits = dict(limits)
            self.names = tuple(dict.fromkeys([n for n, _ in self.problem.objective] + list(self.limits)))
            self._cache = {}
        lb = np.array([self.problem.bounds[n][0] for n in self.problem.design]) / self.scale
        ub = np.array([self.problem.bounds[n][1] for n in self.problem.design]) / self.scale
        first = {**self.problem.base, **(start or {})}
        x0 = np.clip(np.array([first[n] for n in self.problem.design]) / self.scale, lb, ub)
        cons = self._order()
        if self.limits:
            cons += [{"type": "ineq", "fun": lambda x: self._evaluate(x)[2],
                      "jac": lambda x: self._evaluate(x)[3]}]
        # deferred: scipy.optimize costs 0.4 s to import, and collocation runs never need it
        from scipy.optimize import minimize
        done = [0]

        def tick(x):
            done[0] += 1
            f, _, c, _ = self._evaluate(x)
            progress(done[0], float(f), float(max(0.0, -np.min(c))) if np.size(c) else 0.0)

        def run(x):
            return minimize(lambda x: self._evaluate(x)[0], x, jac=lambda x: self._evaluate(x)[1],
                            method="SLSQP", bounds=list(zip(lb, ub)), constraints=cons,
                            options={"maxiter": max_iter, "ftol": 1e-10},
                            callback=tick if progress else None)

        def merit(x):
            f, _, c, _ = self._evaluate(np.clip(x, lb, ub))
            return float(f), float(max(0.0, -np.min(c))) if np.size(c) else 0.0

        res, ok, nit = slsqp(run, x0, merit)
        theta = np.clip(res.x, lb, ub)
        values = {n: float(theta[i] * self.scale[i]) for i, n in enumerate(self.problem.design)}
        if "c_min" in values and "c_max" in values and values["c_min"] > values["c_max"]:
            # SLSQP holds a linear constraint to its tolerance: the same car, named c_min <= c_max
            values["c_min"] = values["c_max"]
            theta[self.problem.design.index("c_min")] = values["c_min"] / self.scale[
                self.problem.design.index("c_min")]
        vals = self._measures(theta[None, :])[0]
        measures = dict(zip(self.names, vals.tolist()))
        return Solution(success=ok, status=str(res.message), values=values, measures=measures,
                        objective=self.problem.objective_value(measures),
                        iterations=nit, wall_s=time.perf_counter() - t0,
                        evaluations=self.evaluations, code=int(res.status))
