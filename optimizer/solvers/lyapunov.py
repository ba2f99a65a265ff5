"""The stationary design problem as one small symbolic NLP (CasADi + IPOPT).

For each load case ``c`` the vehicle, written relative to the road, plus the
Wk filter of the seat acceleration is ``x' = A(theta) x + B(theta) w`` with
``w`` the white road velocity of intensity ``q_c``. Its stationary covariance
``P_c`` solves the Lyapunov equation ``A P + P A^T + q B B^T = 0``.

* ``A``, ``B`` and the output rows are Jacobians of
  :meth:`qcar.models.vehicle.VehicleModel.rhs` and ``signals`` (linear, so the
  Jacobians are the matrices): the simulator's own equations, no second copy.
* The upper triangle of every ``P_c`` is a block of NLP variables and the
  upper triangle of the Lyapunov residual is a block of equality constraints:
  about 110 variables for the seat3 car, with exact second derivatives (the
  residual is bilinear in the design and P). A symbolic linear solve of the
  105 x 105 Kronecker system would make every expression dense instead.
* ``P = S P~ S`` with ``S`` the nominal design's standard deviations, so the
  variables ``P~`` are correlations of order 1 and the residual is written as
  ``S^-1 (A P + P A^T + q B B^T) S^-1``.
* Objective: the weighted sum of the case's r.m.s. values (square roots of
  ``c P c^T``), aggregated over cases by the weighted mean or by the worst
  case (epigraph variable ``t >= f_c``); constraints ``k^2 c P c^T /
  limit^2 <= 1`` (no root, smooth). The limits are NLP parameters.

The interface mirrors :class:`optimizer.solvers.collocation.Transcription` where it
overlaps (``solve``, ``measure``, ``w_nominal``, ``limit_vector``), so the
driver and the Pareto sweep use either.
"""
from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
from qcar.models import weighting
from qcar.models.stationary import velocity_intensity
from scipy.linalg import solve_continuous_lyapunov

from ..execution.process import deferred
from ..formulation import statistic
from ..formulation.objectives import CONSTRAINTS, OBJECTIVES
from .collocation import Solution, Transcription
from .solution import converged

IPOPT_OPTIONS = {
    # Measured on the default problem (CPU time, median of 9): 19 ms and 18 iterations
    # with IPOPT's defaults, 13 ms and 11 iterations with these three.
    "ipopt.mu_strategy": "adaptive",
    "ipopt.mumps_permuting_scaling": 0,
    "ipopt.mumps_scaling": 0,
    "ipopt.mumps_pivot_order": 0,
    "ipopt.print_level": 0,
    "ipopt.tol": 1e-10,
    "ipopt.max_iter": 300,
    "ipopt.sb": "yes",
    "print_time": False,
}

#: The signals whose stationary variance the NLP needs.
SIGNALS = ("seat_wacc", "seat_acc", "seat_defl", "susp_defl", "tire_force")


@dataclass(frozen=True)
class Case:
    """One load case of a stationary problem.

    Attributes
    ----------
    name : str
        Label in reports.
    params : dict
        Full vehicle parameters (SI); the design variables are replaced.
    road_class : str
        ISO 8608 class.
    speed : float
        Forward speed (m/s).
    weight : float
        Weight in the mean aggregate (> 0).
    limits : dict
        Per-case limits overriding the shared ones (constraint -> value).
    """

    name: str
    params: dict[str, float]
    road_class: str
    speed: float
    weight: float = 1.0
    limits: dict[str, float] = field(default_factory=dict)


def linear_system(model, p: Mapping) -> tuple[ca.SX, ca.SX, dict[str, ca.SX]]:
    """``A``, ``B`` (road velocity in) and output rows of the relative-coordinate
    vehicle plus the Wk filter, as CasADi expressions of the parameters ``p``.

    Positions relative to the road leave the equations unchanged (a rigid lift
    of every mass with the road stretches no spring), and the road height drops
    out: ``B`` is the road-velocity column minus the lift of every position.
    """
    nv = model.nstates
    x = ca.SX.sym("x", nv)
    xr, vr = ca.SX.sym("xr"), ca.SX.sym("vr")
    xs = [x[i] for i in range(nv)]
    dx = ca.vertcat(*model.rhs(p, xs, xr, vr))
    sig = model.signals(p, xs, xr, vr)
    a_v = ca.jacobian(dx, x)
    lift = np.zeros(nv)
    lift[:model.ndof] = 1.0
    b_v = ca.jacobian(dx, vr) - ca.DM(lift)
    rows = {}
    for name in SIGNALS[1:]:
        rows[name] = (ca.jacobian(ca.vertcat(sig[name]), x), ca.jacobian(ca.vertcat(sig[name]), vr))
    af, bf, cf, df = weighting.statespace("wk")
    nf = af.shape[0]
    c_acc, d_acc = rows["seat_acc"]
    a = ca.blockcat([[a_v, ca.SX(nv, nf)], [ca.DM(bf) @ c_acc, ca.DM(af)]])
    b = ca.vertcat(b_v, ca.DM(bf) @ d_acc)
    out = {"seat_wacc": (ca.horzcat(df * c_acc, ca.DM(cf).T), df * d_acc)}
    for name, (c, d) in rows.items():
        out[name] = (ca.horzcat(c, ca.SX(1, nf)), d)
    return a, b, out


class LyapunovNLP:
    """The stationary NLP of a :class:`DesignProblem`: built once, solved many times.

    Parameters
    ----------
    problem : DesignProblem
        The resolved problem, with ``statistic == "stationary"``.
    cases : list of Case, optional
        Load cases; default the problem's own vehicle, road class and speed.
    aggregate : {"mean", "max"}
        How the cases' objectives combine.
    """

    #: IPOPT options of every solve (the Pareto sweep's epigraph solve uses them too).
    ipopt_options = IPOPT_OPTIONS

    def __init__(self, problem, cases: list[Case] | None = None, aggregate: str = "mean") -> None:
        t0 = time.perf_counter()
        self.problem = problem
        self.sigma = float(problem.sigma)
        if cases is None:
            road = statistic.stationary_road(problem.scenario)
            cases = [Case("scenario", dict(problem.base), road.road_class, problem.scenario.speed)]
        self.cases = list(cases)
        self.aggregate = aggregate
        model = problem.model
        design = problem.design
        self.scale_p = np.array([problem.base[n] or 0.5 * sum(problem.bounds[n]) for n in design])
        self.obj_names = tuple(dict.fromkeys(n for n, _ in problem.objective))
        self.peak_names = tuple(c for c in problem.limits if CONSTRAINTS[c].power == 0)
        self.rms_names = tuple(c for c in problem.limits if CONSTRAINTS[c].power != 0)
        names = self.obj_names + self.peak_names + self.rms_names
        for case in self.cases:
            statistic.check_measures(names, model, case.params)
        theta = ca.SX.sym("theta", len(design))
        npar = len(self.peak_names) + len(self.rms_names)
        par = ca.SX.sym("limits", npar * len(self.cases))
        theta_nom = np.clip(np.array([problem.base[n] for n in design]) / self.scale_p,
                            self.lbp, self.ubp)
        w_parts, g_parts, lbg, ubg, x0 = [theta], [], [], [], [theta_nom]
        f_cases, f_squares, meas_exprs = [], [], []
        self._pfun, self._scales = [], []
        for ci, case in enumerate(self.cases):
            p_sym = dict(case.params)
            for i, n in enumerate(design):
                p_sym[n] = theta[i] * self.scale_p[i]
            a, b, rows = linear_system(model, p_sym)
            sys_fun = ca.Function("sys", [theta], [a, b])
            q = float(velocity_intensity(case.road_class, case.speed))
            a0, b0 = (np.asarray(m) for m in sys_fun(theta_nom))
            p_nom = solve_continuous_lyapunov(a0, -q * b0 @ b0.T)
            s = np.sqrt(np.maximum(np.diag(p_nom), 1e-300))
            n = a0.shape[0]
            iu = np.triu_indices(n)
            pv = ca.SX.sym(f"P{ci}", len(iu[0]))
            pt = ca.SX(n, n)
            for k, (i, j) in enumerate(zip(*iu)):
                pt[i, j] = pv[k]
                pt[j, i] = pv[k]
            sinv = ca.DM(np.diag(1.0 / s))
            a_t = sinv @ a @ ca.DM(np.diag(s))
            b_t = sinv @ b
            res = a_t @ pt + pt @ a_t.T + q * (b_t @ b_t.T)
            g_parts.append(ca.vertcat(*[res[i, j] for i, j in zip(*iu)]))
            lbg.append(np.zeros(len(iu[0])))
            ubg.append(np.zeros(len(iu[0])))
            w_parts.append(pv)
            x0.append((p_nom / np.outer(s, s))[iu])
            self._pfun.append(sys_fun)
            self._scales.append((s, iu, q))
            load = float(model.static_wheel_load(case.params))
            var = {}
            for name in SIGNALS:
                c, d = rows[name]
                ct = c @ ca.DM(np.diag(s))
                var[name] = (ct @ pt @ ct.T)[0, 0]

            def value(m_name, var=var, load=load):
                m = OBJECTIVES[m_name] if m_name in OBJECTIVES else CONSTRAINTS[m_name]
                v = var[m.signal] * statistic.factor(m_name, self.sigma) ** 2
                return v / load ** 2 if m.per_static_load else v

            # fmax: an iterate's P need not be positive semi-definite, and sqrt must not give NaN
            f_cases.append(sum(wt * ca.sqrt(ca.fmax(value(nm), 0)) for nm, wt in problem.objective))
            f_squares.append(sum(wt ** 2 * value(nm) for nm, wt in problem.objective))
            meas_exprs.append(ca.vertcat(*[ca.sqrt(value(nm)) for nm in names]))
            for j, cname in enumerate(self.peak_names + self.rms_names):
                g_parts.append(value(cname) / par[ci * npar + j] ** 2)
                lbg.append(np.array([-np.inf]))
                ubg.append(np.ones(1))
        self.n_eq = int(sum(len(sc[1][0]) for sc in self._scales))
        self.names = names
        self.f_nom = 1.0
        weights = np.array([c.weight for c in self.cases], float)
        f_nom_cases = ca.Function("fc", [ca.vertcat(*w_parts)], [ca.vertcat(*f_cases)])(
            np.concatenate(x0)).full().reshape(-1)
        self.f_nom = float(max(f_nom_cases.max() if aggregate == "max" else
                               weights @ f_nom_cases / weights.sum(), 1e-300))
        wv = ca.vertcat(*w_parts)
        if aggregate == "max":
            t = ca.SX.sym("t")
            wv = ca.vertcat(wv, t)
            x0.append(np.array([f_nom_cases.max() / self.f_nom * 1.0001]))
            obj = t
            single = len(problem.objective) == 1
            for fc, fsq in zip(f_cases, f_squares):
                # one objective term: f_c <= t as f_c^2 <= t^2 (t >= 0), smooth and without a root
                g_parts.append(fsq / self.f_nom ** 2 - t ** 2 if single else fc / self.f_nom - t)
                lbg.append(np.array([-np.inf]))
                ubg.append(np.zeros(1))
        else:
            obj = sum(float(wgt) * fc for wgt, fc in zip(weights, f_cases)) / weights.sum() / self.f_nom
        g = ca.vertcat(*g_parts)
        self.lbg, self.ubg = np.concatenate(lbg), np.concatenate(ubg)
        self.nlp_variables = int(wv.numel())
        self.nlp_constraints = int(g.numel())
        self._nlp = {"x": wv, "f": obj, "g": g, "p": par}
        self.solver = ca.nlpsol("lyapunov", "ipopt", self._nlp, IPOPT_OPTIONS)
        self._measures = ca.Function("measures", [wv], [ca.horzcat(*meas_exprs)])
        nfree = self.nlp_variables - len(design)
        self.lbw = np.concatenate([self.lbp, np.full(nfree, -np.inf)])
        if aggregate == "max":
            self.lbw[-1] = 0.0
        self.ubw = np.concatenate([self.ubp, np.full(nfree, np.inf)])
        self.w_nominal = np.concatenate(x0)
        self.build_s = time.perf_counter() - t0

    # the same scaled design bounds as the collocation NLP (problem bounds / scale_p)
    lbp = Transcription.lbp
    ubp = Transcription.ubp

    @property
    def nlp(self) -> dict:
        """The NLP as CasADi expressions ``{"x", "f", "g", "p"}``, for special solves
        built on it (:func:`optimizer.solvers.methods.minimise_limit`)."""
        return dict(self._nlp)

    def start_point(self, values: Mapping[str, float]) -> np.ndarray:
        """Decision vector of a design: its covariances from a numeric Lyapunov solve."""
        theta = np.array([float(values.get(n, self.problem.base[n])) for n in self.problem.design])
        theta = np.clip(theta / self.scale_p, self.lbp, self.ubp)
        parts = [theta]
        for sys_fun, (s, iu, q) in zip(self._pfun, self._scales):
            a0, b0 = (np.asarray(m) for m in sys_fun(theta))
            p = solve_continuous_lyapunov(a0, -q * b0 @ b0.T)
            parts.append((p / np.outer(s, s))[iu])
        w = np.concatenate(parts)
        if self.aggregate == "max":
            f = self.case_measures(np.append(w, 0.0))
            fc = [sum(wt * m[nm] for nm, wt in self.problem.objective) for m in f]
            w = np.append(w, max(fc) / self.f_nom * 1.0001)
        return w

    def limit_vector(self, limits: Mapping[str, float]) -> np.ndarray:
        """NLP parameters: per case, the peak then r.m.s. limits (a case's own
        limit overrides the shared one)."""
        names = self.peak_names + self.rms_names
        return np.array([float(case.limits.get(c, limits[c])) for case in self.cases for c in names])

    def case_measures(self, w: np.ndarray) -> list[dict[str, float]]:
        """Per case, the NLP's values of every objective term and constraint."""
        m = np.asarray(self._measures(w))
        return [dict(zip(self.names, m[:, i].tolist())) for i in range(m.shape[1])]

    def measure(self, w: np.ndarray) -> dict[str, float]:
        """The worst case's value of every measure (the only case's, for one)."""
        per = self.case_measures(w)
        return {n: max(c[n] for c in per) for n in self.names}

    def theta_of(self, w: np.ndarray) -> np.ndarray:
        """Scaled design variables of a decision vector."""
        return np.asarray(w[:len(self.problem.design)], dtype=float)

    def solve(self, limits: Mapping[str, float], w0: np.ndarray | None = None,
              lam_x0: np.ndarray | None = None, lam_g0: np.ndarray | None = None,
              start: Mapping[str, float] | None = None) -> Solution:
        """Solve for ``limits`` from ``w0``, a ``start`` design or the nominal design.

        ``lam_x0``/``lam_g0`` are accepted for interface compatibility with the
        collocation warm start; the NLP is small enough that a primal start suffices.
        """
        if w0 is None:
            w0 = self.start_point(start) if start else self.w_nominal
        t0 = time.perf_counter()
        with deferred():  # a Ctrl-C is raised once IPOPT returns (no CasADi warning)
            res = self.solver(x0=w0, lbx=self.lbw, ubx=self.ubw, lbg=self.lbg, ubg=self.ubg,
                              p=self.limit_vector(limits))
        wall = time.perf_counter() - t0
        stats = self.solver.stats()
        w = np.asarray(res["x"]).reshape(-1)
        theta = self.theta_of(w)
        values = {n: float(theta[i] * self.scale_p[i]) for i, n in enumerate(self.problem.design)}
        meas = self.measure(w)
        lam_g = np.asarray(res["lam_g"]).reshape(-1)
        return Solution(success=converged("ipopt", stats.get("return_status")),
                        status=str(stats.get("return_status")), code=str(stats.get("return_status")),
                        values=values, measures=meas,
                        objective=float(res["f"]) * self.f_nom,
                        iterations=int(stats.get("iter_count", -1)), wall_s=wall, w=w,
                        lam_x=np.asarray(res["lam_x"]).reshape(-1), lam_g=lam_g)
