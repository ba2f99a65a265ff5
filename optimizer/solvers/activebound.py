"""The clairvoyant active bound: the best actuator force trajectory on one record.

The passive elements are the problem's (fixed); an actuator force ``d(t)`` acts between
body and wheel (``-d`` on the body, ``+d`` on the wheel, like the suspension force,
:meth:`models.vehicle.VehicleModel.rhs`), with full knowledge of the road. Direct
collocation finds the ``d(t)`` that minimises the problem's objective under its limits
and ``|d| <= force_max`` (and ``|d'| <= rate_max``):

* the grid is the design NLP's (:mod:`optimizer.solvers.collocation`: Radau, the same
  one-point function of the model and the Wk filter, :func:`~.collocation.point_function`,
  and the same interval defects, :func:`~.collocation.interval_function`), extended over
  the lead-in: the force acts from ``t = -lead_in_s``, where the car starts rigidly lifted
  with the road and the filter at rest (as the simulator starts), so the start state is
  known and no start-state model is needed. The lead-in is cut into equal intervals no
  longer than the window's; the objective and the limits count ``0 <= t <= T`` only;
* ``d`` is continuous and linear within each interval: its values at the interval ends
  are the controls. ``|d| <= force_max`` is then a box on them and holds everywhere,
  ``|d'| <= rate_max`` one linear inequality per interval;
* for the linear car the dynamics are linear in the states and ``d``, the limits are
  linear inequalities at every collocation point (peaks as ``|value| <= limit``) and the
  objective is a norm of a linear function (the weighted r.m.s. through the Wk filter is
  the root of a convex quadratic): **the problem is convex**, its optimum is the global
  one, whatever the start (checked by solving from two starts).

The force is reported at the simulator's samples (``d`` at every sample of
:meth:`models.scenario.Scenario.grid`), which the exact simulator holds linear in between
(:func:`models.linear.simulate`'s ``force``); where an interval end falls between two
samples the held force differs from the collocated one within that sample only.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import casadi as ca
import numpy as np

from ..execution.process import check_interrupt, deferred
from ..formulation.errors import UsageError
from ..formulation.objectives import CONSTRAINTS, OBJECTIVES, objective_value
from ..formulation.problem import DesignProblem
from .collocation import (
    IPOPT_OPTIONS,
    MAX_POINTS,
    STARTED_OPTIONS,
    Grid,
    grid_intervals,
    interval_function,
    point_function,
    quad_scales,
    quad_values,
    radau_coefficients,
    state_scales,
)
from .solution import converged

__all__ = ["BoundSolution", "BoundTranscription"]

#: Weight of the mean square of the scaled force (``d / force_scale``) added to the scaled
#: objective (the nominal design's is 1): see :meth:`BoundTranscription._build`.
REGULARISER = 1e-6
#: IPOPT options of the bound when it is a QP (a quadratic objective, linear constraints):
#: derivatives evaluated once.
QP_OPTIONS = {"ipopt.hessian_constant": "yes", "ipopt.jac_c_constant": "yes",
              "ipopt.jac_d_constant": "yes"}


@dataclass
class BoundSolution:
    """One solve of the active bound.

    Attributes
    ----------
    success : bool
        IPOPT converged (the status rule's accepted statuses).
    status : str
        IPOPT's return status.
    nodes_t, nodes_force : ndarray
        Interval ends (s, ``-lead_in_s .. T``) and the force there (N); the force is linear
        in between.
    measures : dict
        Objective terms and constraints as the collocation evaluates them.
    objective : float
        The objective (collocation value).
    iterations : int
        IPOPT iterations.
    wall_s : float
        Wall time of the solve (s).
    w : ndarray
        The NLP's primal point (a start for the next solve).
    """

    success: bool
    status: str
    nodes_t: np.ndarray
    nodes_force: np.ndarray
    measures: dict[str, float]
    objective: float
    iterations: int
    wall_s: float
    w: np.ndarray

    def force_at(self, t: np.ndarray) -> np.ndarray:
        """The force (N) at times ``t`` (s): linear between the interval ends."""
        return np.interp(t, self.nodes_t, self.nodes_force)


class BoundTranscription:
    """The active-bound NLP of a problem (its passive design fixed), built once.

    Parameters
    ----------
    problem : DesignProblem
        The car, the scenario, the objective and the limits; its design variables are
        ignored (the passive elements are the base parameters).
    force_scale : float
        Force (N) the NLP scales the actuator force by: the largest force limit it
        will be solved for (a front builds it once for its largest).
    grid : Grid, optional
        Collocation grid (default 150 intervals/s, degree 3).
    progress : callable, optional
        ``progress(iteration, objective, infeasibility)`` after every IPOPT iteration.
    """

    def __init__(self, problem: DesignProblem, force_scale: float, grid: Grid | None = None,
                 progress=None) -> None:
        t0 = time.perf_counter()
        problem = replace(problem, design=(), bounds={})
        self.problem = problem
        self.grid = grid or Grid()
        d = self.grid.degree
        sc = problem.scenario
        h, k_eval = grid_intervals(sc.duration_s, self.grid)
        lead = sc.lead_in_s
        k_lead = int(math.ceil(lead / h - 1e-9)) if lead > 0 else 0
        h_lead = lead / k_lead if k_lead else h
        self.k_lead, self.k_eval, self.k = k_lead, k_eval, k_lead + k_eval
        if self.k * d > MAX_POINTS:
            raise UsageError(f"the active bound's grid (lead-in included) has {self.k} intervals x degree "
                             f"{d} = {self.k * d:,} points; at most {MAX_POINTS:,}: lower --grid-rate, "
                             "shorten the drive or its lead-in")
        self.hk = np.concatenate([np.full(k_lead, h_lead), np.full(k_eval, h)])
        self.nodes_t = np.concatenate([-lead + h_lead * np.arange(k_lead), h * np.arange(k_eval + 1)])
        tau, cmat, _, bq = radau_coefficients(d)
        self.tau = tau
        t = self.nodes_t[:-1, None] + tau[None, 1:] * self.hk[:, None]
        road = sc.make_road()
        x = sc.speed * t.reshape(-1)
        self.road_z, self.road_v = road.height(x), sc.speed * road.slope(x)
        model = problem.model
        self.nv = model.nstates
        self.nx = self.nv + 8  # the Wk filter's states
        self.obj_names = tuple(dict.fromkeys(n for n, _ in problem.objective))
        self.peak_names = tuple(c for c in problem.limits if CONSTRAINTS[c].power == 0)
        self.rms_names = tuple(c for c in problem.limits if CONSTRAINTS[c].power != 0)
        self.quad_names = self.obj_names + self.rms_names
        quad_measures = [OBJECTIVES[n] for n in self.obj_names] + [CONSTRAINTS[c] for c in self.rms_names]
        self.scale_x = state_scales(problem, {})
        self.force_scale = float(force_scale) if force_scale > 0 else 1000.0
        point = point_function(problem, np.ones(0), quad_measures, self.peak_names, force=True)
        interval = interval_function(point, cmat, bq, self.scale_x, d, 0, force=True)
        self.aux_scale = quad_scales(problem, self.quad_names)
        z0, v0 = sc.start_road()
        x_init = np.zeros(self.nx)
        x_init[:model.ndof], x_init[model.ndof:self.nv] = z0, v0  # rigidly lifted, filter at rest
        self._build(interval, d, len(quad_measures), x_init / self.scale_x, progress)
        self.build_s = time.perf_counter() - t0

    def _build(self, interval, d, nq, x_start, progress) -> None:
        k, nx = self.k, self.nx
        nxc = nx * d
        # one mean-square objective and no r.m.s. limit: the objective is the (scaled) integral
        # itself, a convex quadratic of the states with a block-diagonal Hessian, and every
        # constraint is linear (a QP: IPOPT is told so); otherwise running integrals keep the
        # Hessian of the roots sparse, as in the design NLP
        obj_power = OBJECTIVES[self.obj_names[0]].power
        self.qp = len(self.problem.objective) == 1 and not self.rms_names and obj_power == 2
        nqv = 0 if self.qp else nq  # running integrals (variables)
        nb = 1 + nqv + nxc
        self.block = (nqv, nxc)
        w = ca.MX.sym("w", nb * k + 1)
        wm = ca.reshape(w[:nb * k], nb, k)
        dn = ca.horzcat(wm[0, :], w[nb * k])  # the force at the K + 1 interval ends (scaled)
        acc, xcols = wm[1:1 + nqv, :], wm[1 + nqv:, :]
        # the force at the collocation points: linear within each interval, point-major
        fpts = ca.vertcat(*[(1 - self.tau[j]) * dn[:, :k] + self.tau[j] * dn[:, 1:] for j in range(1, d + 1)])
        f_phys = ca.reshape(fpts, 1, k * d) * self.force_scale
        xlast = xcols[(d - 1) * nx:, :]
        starts = ca.horzcat(ca.DM(x_start), xlast[:, :k - 1])
        xmat = ca.reshape(xcols, nx, k * d)
        hrow = np.repeat(self.hk, d)[None, :]
        inputs = ca.DM(np.vstack([self.road_z[None, :], self.road_v[None, :], hrow]))
        defects, quad, path = interval.map(k)(starts, xmat, ca.DM.zeros(0, k), inputs, f_phys)
        npar = len(self.peak_names) + len(self.rms_names)
        par = ca.MX.sym("limits", npar)
        mask = np.r_[np.zeros(self.k_lead), np.ones(self.k_eval)]  # the window 0..T counts, not the lead-in
        qs = quad * ca.DM(mask[None, :] / self.aux_scale[:, None])
        prev = ca.horzcat(ca.DM.zeros(nqv, 1), acc[:, :k - 1])
        rate = (dn[:, 1:] - dn[:, :k]) * self.force_scale / ca.DM(self.hk[None, :])
        if self.qp:
            g_parts, n_eq = [ca.vec(defects)], nxc * k
        else:
            g_parts, n_eq = [ca.vec(defects), ca.vec(acc - prev - qs)], nxc * k + nq * k
        lbg, ubg = [np.zeros(n_eq)], [np.zeros(n_eq)]
        self.n_eq = n_eq
        self.n_def = nxc * k
        g_parts.append(ca.vec(rate))  # |d'| <= rate_max: the bounds are set per solve
        self.rate_rows = slice(n_eq, n_eq + k)
        lbg.append(np.full(k, -np.inf))
        ubg.append(np.full(k, np.inf))
        npts = self.k_eval * d
        window = path[:, self.k_lead * d:]
        for i, c in enumerate(self.peak_names):
            g_parts.append(ca.vec(window[i, :]) / par[i])
            lbg.append(np.full(npts, -np.inf) if CONSTRAINTS[c].one_sided else -np.ones(npts))
            ubg.append(np.ones(npts))
        total = ca.sum2(qs) if self.qp else acc[:, k - 1]
        final = total * ca.DM(self.aux_scale)
        t_eval = self.problem.scenario.duration_s
        vals = quad_values(self.quad_names, final, t_eval)
        for i in range(len(self.rms_names)):
            j = len(self.peak_names) + i
            g_parts.append(final[len(self.obj_names) + i] / t_eval / par[j] ** 2)
            lbg.append(np.array([-np.inf]))
            ubg.append(np.ones(1))
        self.f_nom = max(self.problem.objective_value(self.problem.nominal), 1e-300)
        # the QP's objective: the scaled integral (its root, the measure, is monotone in it)
        obj = total[0] if self.qp else objective_value(self.problem.objective, vals) / self.f_nom
        # a tiny force regulariser: a force long before t = 0 hardly changes the window, so
        # without it the Hessian is nearly singular there (IPOPT regularised and cut its steps);
        # it makes the optimum unique (the least-force one) and costs at most REGULARISER of
        # the scaled objective (|d| <= force_scale)
        wts = np.r_[self.hk, 0.0] + np.r_[0.0, self.hk]
        obj = obj + REGULARISER * ca.dot(ca.DM(wts / wts.sum()), ca.vec(dn) ** 2)
        g = ca.vertcat(*g_parts)
        self.lbg, self.ubg = np.concatenate(lbg), np.concatenate(ubg)
        self.nlp_variables, self.nlp_constraints = int(w.numel()), int(g.numel())
        self._grid_fn = ca.Function("bound_grid", [w, par], [quad])
        self._measures = ca.Function("bound_measures", [w, par], [
            ca.vertcat(*[vals[n] for n in self.quad_names]) if self.quad_names else ca.MX(0, 1),
            ca.vertcat(*[ca.mmax(window[i, :] if CONSTRAINTS[c].one_sided else ca.fabs(window[i, :]))
                         for i, c in enumerate(self.peak_names)]) if self.peak_names else ca.MX(0, 1)])
        from ..execution.progress import ipopt_callback

        # kept on self: CasADi holds only a reference; it is where a Ctrl-C stops IPOPT
        self._callback = ipopt_callback(self.nlp_variables, self.nlp_constraints, self.lbg, self.ubg,
                                        progress)
        self._nlp = {"x": w, "f": obj, "g": g, "p": par}
        self._solvers: dict[str, ca.Function] = {}
        self._jac_g = self._solver("cold").get_function("nlp_jac_g")
        self._nb = nb
        self.npar = npar

    def _solver(self, kind: str) -> ca.Function:
        if kind not in self._solvers:
            extra = dict(STARTED_OPTIONS) if kind == "started" else {}
            if self.qp:
                extra.update(QP_OPTIONS)
            self._solvers[kind] = ca.nlpsol(f"bound_{kind}", "ipopt", self._nlp, {
                **IPOPT_OPTIONS, **extra, "iteration_callback": self._callback})
        return self._solvers[kind]

    # ---- decision vectors ------------------------------------------------------------------

    def _pack(self, forces: np.ndarray, states: np.ndarray, acc: np.ndarray) -> np.ndarray:
        """Decision vector from node forces (K+1, scaled), states (nx, K*d, scaled), integrals (nq, K)."""
        d, k = self.grid.degree, self.k
        xcols = states.reshape(self.nx, k, d).transpose(2, 0, 1).reshape(self.nx * d, k)
        blocks = np.vstack([forces[None, :k], acc, xcols])
        return np.append(blocks.T.reshape(-1), forces[k])

    def _forces_of(self, w: np.ndarray) -> np.ndarray:
        """Scaled node forces (K+1) of a decision vector."""
        return np.append(np.asarray(w[:self._nb * self.k]).reshape(self.k, self._nb)[:, 0], w[-1])

    def guess(self, nodes_force: np.ndarray | None = None) -> np.ndarray:
        """Decision vector of a force at the interval ends (N; default 0, the passive car) and
        the trajectory it drives: one sparse linear solve (the defects are linear)."""
        nq, nxc = self.block
        k = self.k
        f = np.zeros(k + 1) if nodes_force is None else np.asarray(nodes_force, float) / self.force_scale
        w0 = self._pack(f, np.zeros((self.nx, k * self.grid.degree)), np.zeros((nq, k)))
        g0, jm = self._jac_g(w0, np.ones(self.npar))
        cols = (np.arange(k)[:, None] * self._nb + 1 + nq + np.arange(nxc)[None, :]).reshape(-1)
        a = jm[ca.Slice(0, self.n_def), cols.tolist()]
        sol = np.asarray(ca.solve(a, -g0[:self.n_def], "csparse")).reshape(-1)
        xs = sol.reshape(k * self.grid.degree, self.nx).T
        w1 = self._pack(f, xs, np.zeros((nq, k)))
        if self.qp:
            return w1
        quad = np.asarray(self._grid_fn(w1, np.ones(self.npar)))
        mask = np.r_[np.zeros(self.k_lead), np.ones(self.k_eval)]
        acc = np.cumsum(quad * mask[None, :] / self.aux_scale[:, None], axis=1)
        return self._pack(f, xs, acc)

    def measure(self, w: np.ndarray) -> dict[str, float]:
        """Collocation values of the objective terms and constraints at ``w``."""
        q, pk = self._measures(w, np.ones(self.npar))
        out = dict(zip(self.quad_names, np.asarray(q).reshape(-1).tolist()))
        out.update(zip(self.peak_names, np.asarray(pk).reshape(-1).tolist()))
        return out

    # ---- solving -------------------------------------------------------------------------

    def solve(self, limits: dict[str, float], force_max: float, rate_max: float | None = None,
              start: np.ndarray | None = None) -> BoundSolution:
        """Solve for ``limits`` (the NLP's, SI), ``|d| <= force_max`` (N) and ``|d'| <= rate_max``
        (N/s; None: no rate limit), from the decision vector ``start`` (default the passive car's
        trajectory, :meth:`guess`); a start other than the default uses the started options."""
        fm = float(force_max) / self.force_scale
        lbw = np.full(self.nlp_variables, -np.inf)
        ubw = np.full(self.nlp_variables, np.inf)
        fcols = np.append(np.arange(self.k) * self._nb, self.nlp_variables - 1)
        lbw[fcols], ubw[fcols] = -fm, fm
        lbg, ubg = self.lbg.copy(), self.ubg.copy()
        if rate_max is not None:
            lbg[self.rate_rows], ubg[self.rate_rows] = -float(rate_max), float(rate_max)
        names = self.peak_names + self.rms_names
        par = np.array([limits[c] for c in names], dtype=float)
        w0 = self.guess() if start is None else np.clip(np.asarray(start, float), lbw, ubw)
        solver = self._solver("cold" if start is None else "started")
        t0 = time.perf_counter()
        with deferred():  # Ctrl-C stops IPOPT at its next iteration, then raises here
            res = solver(x0=w0, lbx=lbw, ubx=ubw, lbg=lbg, ubg=ubg, p=par)
        check_interrupt()
        wall = time.perf_counter() - t0
        stats = solver.stats()
        w = np.asarray(res["x"]).reshape(-1)
        meas = self.measure(w)
        status = str(stats.get("return_status"))
        return BoundSolution(success=converged("ipopt", status), status=status, nodes_t=self.nodes_t.copy(),
                             nodes_force=self._forces_of(w) * self.force_scale, measures=meas,
                             objective=self.problem.objective_value(meas),
                             iterations=int(stats.get("iter_count", -1)), wall_s=wall, w=w)
