"""Direct-collocation transcription of the design problem (CasADi + IPOPT).

The evaluated window ``0 .. T`` is cut into equal intervals; on each, the
states (vehicle plus the Wk filter of the seat acceleration) are a
polynomial through Radau points (degree 3 by default). The discarded lead-in
is not on the grid: the state at t = 0 is a local second-order model of the
design from exact propagations (:mod:`optimizer.solvers.start_state`), re-centred
until the solution lies within 2% of its centre. One interval's
defects, quadratures and path-constraint values form an SX Function that is
``map``-ped over the grid, so building the NLP costs milliseconds.

* The symbolic right-hand side is :meth:`models.vehicle.VehicleModel.rhs`,
  the same definition that gives the simulator its matrices.
* The Wk filter states are in the transcription, so the objective is the
  ISO weighted r.m.s. itself, ``sqrt(1/T int a_w^2 dt)`` by Radau quadrature.
* Peak constraints hold at every collocation point of 0 <= t <= T, as
  ``value / limit`` in [-1, 1] (a one-sided peak, ``lift_off``, below 1
  only); the limits are NLP *parameters*, so a
  Pareto sweep changes them without rebuilding anything.
* Design variables are scaled by their nominal values, states by the
  nominal trajectory's peaks, defects by the same state scales, and the
  objective by its nominal value.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import casadi as ca
import numpy as np
from qcar.models import weighting
from qcar.models.linear import propagate
from qcar.models.nonlinear import simulate
from qcar.models.vehicle import StateSpace

from ..execution.process import check_interrupt, deferred
from ..formulation.objectives import CONSTRAINTS, OBJECTIVES, objective_value
from ..formulation.problem import DesignProblem
from .solution import Solution, converged
from .start_state import MAX_RECENTRES, RADIUS, StartModel

__all__ = ["IPOPT_OPTIONS", "WARM_MAX_ITER", "Grid", "Solution", "Transcription", "radau_coefficients"]

# CasADi's OpenBLAS threads: a process-wide setting, made at the CLI entry (optimizer/cli.py).

IPOPT_OPTIONS = {
    # Measured on this problem: MUMPS' default permuting scaling took 38 s, without it 0.9 s.
    "ipopt.mumps_permuting_scaling": 0,
    "ipopt.mumps_scaling": 0,
    "ipopt.mumps_pivot_order": 0,  # AMD: measured 3.7 s against 5.1 s for the automatic choice
    "ipopt.print_level": 0,
    "ipopt.tol": 1e-8,
    "ipopt.max_iter": 500,
    "ipopt.sb": "yes",
    "print_time": False,
    # a NaN at a trial point is IPOPT's business (it cuts the step); CasADi's
    # "NaN detected" line on stderr is noise in a successful run (issue 11)
    "show_eval_warnings": False,
}


#: Iteration budget of a warm-started solve. A neighbour's solution usually
#: converges in 6-30 iterations; one that needs more is a bad start (measured on a
#: tyre-load front: 335 and 500 iterations where a cold solve took 26-27), so the
#: caller is better served by a cold restart (see optimizer.pareto).
WARM_MAX_ITER = 60

#: IPOPT options of a solve started from a good design without multipliers (the
#: global phase's candidate): a small barrier parameter and bound push keep IPOPT
#: near the start instead of pushing it into the interior first. mu_init 1e-5, not
#: 1e-4: on five problems (benchmarks/bench_started.py) 10-23 iterations instead of
#: 14-30 (the default 10 instead of 14), the same optima to 2e-7.
STARTED_OPTIONS = {"ipopt.mu_init": 1e-5, "ipopt.bound_push": 1e-6, "ipopt.bound_frac": 1e-6}
#: IPOPT options of a solve warm-started from a neighbour's primal and dual solution.
WARM_OPTIONS = {"ipopt.warm_start_init_point": "yes", "ipopt.warm_start_bound_push": 1e-9,
                "ipopt.warm_start_mult_bound_push": 1e-9, "ipopt.mu_init": 1e-6,
                "ipopt.max_iter": WARM_MAX_ITER}
#: The IPOPT solvers of one NLP, by kind, and their options beyond :data:`IPOPT_OPTIONS`.
SOLVER_KINDS = {"cold": {}, "started": STARTED_OPTIONS, "warm": WARM_OPTIONS}


#: Width of each smoothed switch of a nonlinear car, as a fraction of its own scale on the
#: nominal design (:func:`smoothing_widths`); measured in docs/design-notes.md.
SMOOTHING = 0.01
#: Newton steps (and the tolerance on the scaled defects) of a nonlinear car's trajectory.
NEWTON_STEPS = 30
NEWTON_TOL = 1e-10


def smoothed_step(value, width: float):
    """The smoothed Heaviside step of a switch's ``value``: ``(1 + tanh(value / width)) / 2``;
    within 1e-4 of the exact 0/1 beyond 5 widths from the switch."""
    return 0.5 * (1.0 + ca.tanh(value / width))


def smoothing_widths(problem: DesignProblem) -> dict[str, float]:
    """The width (in the switch's own unit) of each switch of the problem's car: :data:`SMOOTHING`
    times the nominal design's r.m.s. of the signal it switches on (the suspension's or the
    seat's deflection velocity, m/s; the suspension deflection, m, for a stop; the static wheel
    load W, N, for lift-off), so that the smoothing is the same share of every switch's range."""
    model, sim = problem.model, problem.nominal_simulation
    if sim is None:
        sim = problem.simulate({})
    s = sim.signals

    def rms(x):
        return float(np.sqrt(np.mean(np.asarray(x, float) ** 2))) or 1.0

    refs = {"rate": rms(s["body_vel"][0] - s["wheel_vel"][0]),
            "seat": rms(s["seat_vel"][0] - s["body_vel"][0]) if model.seat_elements else 1.0,
            "defl": rms(s["susp_defl"][0]),
            "load": float(model.static_wheel_load(problem.base))}
    names = model.switch_values(problem.base, [0.0] * model.nstates, 0.0, 0.0)
    kind = {"seat_rebound": "seat", "lift_off": "load"}
    out = {}
    for k in names:
        ref = kind.get(k, "defl" if k.startswith("stop_") else "rate")
        out[k] = SMOOTHING * refs[ref]
    return out


#: Most collocation points (intervals x degree) of one NLP: about a million NLP
#: variables (the default problem has 1,800 points).
MAX_POINTS = 60_000
VARIABLES_PER_POINT = 16


@dataclass(frozen=True)
class Grid:
    """Collocation grid settings.

    Attributes
    ----------
    intervals_per_s : float
        Collocation intervals per second over the evaluated window 0..T.
    degree : int
        Radau polynomial degree (points per interval).
    """

    intervals_per_s: float = 150.0
    degree: int = 3


def radau_coefficients(d: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Radau points ``tau`` (with 0 first), derivative matrix ``C``, end weights
    ``D`` and quadrature weights ``B`` of the Lagrange basis on [0, 1]."""
    tau = np.append(0.0, ca.collocation_points(d, "radau"))
    c = np.zeros((d + 1, d + 1))
    dvec = np.zeros(d + 1)
    b = np.zeros(d + 1)
    for j in range(d + 1):
        poly = np.poly1d([1.0])
        for r in range(d + 1):
            if r != j:
                poly *= np.poly1d([1.0, -tau[r]]) / (tau[j] - tau[r])
        dvec[j] = poly(1.0)
        dp = np.polyder(poly)
        for r in range(d + 1):
            c[j, r] = dp(tau[r])
    # Quadrature: the Radau rule on tau_1..tau_d alone (exact to degree 2d - 2);
    # the basis including tau_0 = 0 would give the trapezoid rule at d = 1.
    for j in range(1, d + 1):
        poly = np.poly1d([1.0])
        for r in range(1, d + 1):
            if r != j:
                poly *= np.poly1d([1.0, -tau[r]]) / (tau[j] - tau[r])
        b[j] = np.polyint(poly)(1.0)
    return tau, c, dvec, b


def grid_intervals(duration_s: float, grid: Grid) -> tuple[float, int]:
    """The interval length (s) and the number of collocation intervals of a record.

    Raises
    ------
    UsageError
        If the duration is not a whole number of intervals, or the grid would
        exceed :data:`MAX_POINTS` collocation points (checked before anything
        is allocated).
    """
    from ..formulation.errors import UsageError

    h = 1.0 / grid.intervals_per_s
    k = int(round(duration_s / h))
    if abs(k * h - duration_s) > 1e-9:
        raise UsageError("the duration must be a whole multiple of the collocation "
                         f"step {h:g} s (see --grid-rate)")
    points = k * grid.degree
    if points > MAX_POINTS:
        raise UsageError(f"the collocation grid has {k} intervals x degree {grid.degree} "
                         f"= {points:,} points (about {points * VARIABLES_PER_POINT / 1e6:.2g} million "
                         f"NLP variables); at most {MAX_POINTS:,}: lower --grid-rate or shorten "
                         "the drive")
    return h, k


def point_function(problem: DesignProblem, scale_p: np.ndarray, quad_measures, peak_names,
                   force: bool = False, smoothing: dict | None = None) -> ca.Function:
    """``point(x, theta, xr, vr[, d]) -> (state derivative, integrands, peak signals)`` at one
    collocation point: the model's own equations (``VehicleModel.rhs``/``signals``) and the
    Wk filter driven by the seat acceleration; the design enters as ``theta * scale_p``.

    With ``force`` the point takes the actuator force d (N, :meth:`VehicleModel.rhs`) as a
    last input. A nonlinear car's switches are smoothed steps of ``smoothing``'s widths
    (:meth:`Transcription.smoothing`). Shared by the design NLP (:class:`Transcription`) and the active bound
    (:mod:`optimizer.solvers.activebound`).
    """
    model = problem.model
    af, bf, cf, df = weighting.statespace("wk")
    nv, nf = model.nstates, af.shape[0]
    theta = ca.SX.sym("theta", len(problem.design))
    p_sym = dict(problem.base)
    for i, n in enumerate(problem.design):
        p_sym[n] = theta[i] * scale_p[i]
    static_load = float(model.static_wheel_load(problem.base))
    xs = ca.SX.sym("x", nv + nf)
    xr, vr = ca.SX.sym("xr"), ca.SX.sym("vr")
    dsym = ca.SX.sym("d") if force else None
    xv = [xs[i] for i in range(nv)]
    if problem.nonlinear:  # each switch's indicator, smoothed (see smoothing_widths)
        on = {k: smoothed_step(v, smoothing[k]) for k, v in model.switch_values(p_sym, xv, xr, vr).items()}
        sig = dict(model.signals(p_sym, xv, xr, vr, on, force=dsym))
        sig["tire_airborne"] = 1.0 - sig["tire_contact"]  # airborne_time integrates it
        dxv = model.rhs(p_sym, xv, xr, vr, on, force=dsym)
    else:
        sig = dict(model.signals(p_sym, xv, xr, vr, force=dsym))
        dxv = model.rhs(p_sym, xv, xr, vr, force=dsym)
    z = xs[nv:]
    dz = ca.mtimes(ca.DM(af), z) + ca.DM(bf) * sig["seat_acc"]
    sig["seat_wacc"] = ca.dot(ca.DM(cf), z) + df * sig["seat_acc"]

    def value(m):
        s = sig[m.signal]
        return s / static_load if m.per_static_load else s

    return ca.Function("point", [xs, theta, xr, vr] + ([dsym] if force else []), [
        ca.vertcat(*dxv, dz),
        ca.vertcat(*[value(m) ** m.power for m in quad_measures]) if quad_measures else ca.SX(0, 1),
        ca.vertcat(*[value(CONSTRAINTS[c]) for c in peak_names]) if peak_names else ca.SX(0, 1),
    ])


def interval_function(point: ca.Function, cmat: np.ndarray, bq: np.ndarray, scale_x: np.ndarray,
                      d: int, n_theta: int, force: bool = False) -> ca.Function:
    """``interval(x0, xc, theta, u[, f]) -> (defects, quadratures, path values)`` of one
    Radau interval: ``x0`` the scaled state at its start, ``xc`` (nx, d) at its collocation
    points, ``u`` (3, d) road height, road velocity and the interval length, and with
    ``force`` ``f`` (1, d) the actuator force at the points (``point`` then takes it)."""
    nx = scale_x.size
    sx = ca.DM(scale_x)
    x0 = ca.SX.sym("x0", nx)
    xc = ca.SX.sym("xc", nx, d)
    theta = ca.SX.sym("theta", n_theta)
    u = ca.SX.sym("u", 3, d)  # road height, road velocity, interval length
    fv = ca.SX.sym("f", 1, d)
    hh = u[2, 0]
    pts = [x0] + [xc[:, j] for j in range(d)]
    defects, quad, path = [], 0, []
    for j in range(1, d + 1):
        extra = [fv[0, j - 1]] if force else []
        f, q, g = point(pts[j] * sx, theta, u[0, j - 1], u[1, j - 1], *extra)
        xp = sum(cmat[r, j] * pts[r] for r in range(d + 1))
        defects.append(xp - hh * f / sx)
        quad = quad + bq[j] * hh * q
        path.append(g)
    return ca.Function("interval", [x0, xc, theta, u] + ([fv] if force else []),
                       [ca.horzcat(*defects), quad, ca.horzcat(*path)])


def state_scales(problem: DesignProblem, values: dict[str, float]) -> np.ndarray:
    """Peak |state| of a design from the exact simulator (vehicle) and the
    continuous Wk cascade driven by its seat acceleration (filter states): the
    state scales of a collocation NLP (the nominal simulation when ``values`` is nominal)."""
    model, sc = problem.model, problem.scenario
    names = tuple(f"{b}_disp" for b in model.bodies) + tuple(f"{b}_vel" for b in model.bodies)
    sim = problem.nominal_simulation
    if sim is None or any(v != problem.base[n] for n, v in values.items()):
        # a start other than the nominal design (clipped to the bounds): its own simulation
        sim = simulate(model, problem.params_for(values), sc, names + ("seat_acc",))
    # (the nonlinear simulator for a nonlinear car: models.nonlinear.simulate dispatches)
    peaks = [np.abs(sim.signals[n][0]).max() for n in names]
    # The filter states (from rest at t = 0) by the simulator's exact first-order-hold
    # stepper, as scipy.signal.lsim did (equal to 1e-12), without importing scipy.signal.
    af, bf, _, _ = weighting.statespace("wk")
    nf = af.shape[0]
    filt = StateSpace(af[None], bf[None], np.zeros((1, nf)), np.eye(nf)[None], np.zeros((1, nf)),
                      np.zeros((1, nf)), tuple(f"z{i}" for i in range(nf)))
    zf = propagate(filt, sim.signals["seat_acc"][0], sc.dt, np.zeros((1, nf)))[0]
    peaks += list(np.abs(zf).max(axis=1))
    peaks = np.array(peaks)
    return np.where(peaks > 0, peaks, 1.0)


def quad_scales(problem: DesignProblem, quad_names) -> np.ndarray:
    """Scale of each running integral: the nominal design's own integral (1 where it is 0)."""
    t_eval = problem.scenario.duration_s
    scale = []
    for n in quad_names:
        m = OBJECTIVES[n] if n in OBJECTIVES else CONSTRAINTS[n]
        ref = problem.nominal[n] ** m.power * (t_eval if m.per_time else 1.0)
        scale.append(ref if ref > 0 else 1.0)
    return np.array(scale)


def quad_values(quad_names, final, t_eval: float) -> dict:
    """Each measure of ``quad_names`` from its integral over the window (``final``, SI):
    ``(integral / T) ** (1 / p)`` (or without ``/ T``), for CasADi symbols or floats."""
    vals = {}
    for i, n in enumerate(quad_names):
        m = OBJECTIVES[n] if n in OBJECTIVES else CONSTRAINTS[n]
        vals[n] = (final[i] / t_eval if m.per_time else final[i]) ** (1.0 / m.power)
    return vals


class Transcription:
    """The collocation NLP of a :class:`DesignProblem`, built once, solved many times."""

    def __init__(self, problem: DesignProblem, grid: Grid | None = None, progress=None,
                 first: str = "cold") -> None:
        """Build the NLP; ``progress(iteration, objective, infeasibility)`` is called by IPOPT
        after every iteration of every solver when given (see :mod:`optimizer.execution.progress`).

        ``first`` is the kind of the first solve (:data:`SOLVER_KINDS`: ``cold``
        or ``started``, see :meth:`solve`): its IPOPT solver is built with the
        NLP, and its constraint Jacobian serves the initial guesses. The other
        kinds are built when first used, so a run never builds a solver it
        does not use (each costs 0.5-0.7 s of CPU on the default problem).
        """
        if first not in SOLVER_KINDS:
            raise ValueError(f"first must be one of {', '.join(SOLVER_KINDS)}, got {first!r}")
        t0 = time.perf_counter()
        self._first = first
        self.problem = problem
        self._progress = progress
        self.grid = grid or Grid()
        d = self.grid.degree
        self.h, self.k = grid_intervals(problem.scenario.duration_s, self.grid)
        self.k_eval = self.k
        self.k_lead = 0  # the lead-in is the start-state model's (optimizer.solvers.start_state)
        self.hk = np.full(self.k, self.h)
        tau, cmat, _, bq = radau_coefficients(d)
        self.tau, self.bq = tau, bq
        # Collocation times, interval-major: t[k, j] for j = 1..d
        self.t = (self.h * np.arange(self.k))[:, None] + tau[None, 1:] * self.hk[:, None]
        self.road_z, self.road_v = self._road_samples()
        self.nv = problem.model.nstates
        self.nf = weighting.statespace("wk")[0].shape[0]
        self.nx = self.nv + self.nf
        # Design variables, scaled by nominal (or bound midpoint if nominal is 0)
        self.scale_p = np.array([problem.base[n] or 0.5 * sum(problem.bounds[n]) for n in problem.design])
        self.obj_names = tuple(dict.fromkeys(n for n, _ in problem.objective))
        self.peak_names = tuple(c for c in problem.limits if CONSTRAINTS[c].power == 0)
        self.rms_names = tuple(c for c in problem.limits if CONSTRAINTS[c].power != 0)
        quad_measures = [OBJECTIVES[n] for n in self.obj_names] + [CONSTRAINTS[c] for c in self.rms_names]
        self.smoothing = smoothing_widths(problem) if problem.nonlinear else {}
        point = self._point_function(quad_measures)
        self._point = point
        self.start_model = StartModel(problem, self.scale_p)
        self._fits: dict[bytes, np.ndarray] = {}
        theta_nom = np.array([problem.base[n] for n in problem.design]) / self.scale_p
        theta_nom = np.clip(theta_nom, self.lbp, self.ubp)
        self.scale_x = self._state_scales({n: theta_nom[i] * self.scale_p[i]
                                           for i, n in enumerate(problem.design)})
        self._build_interval(point, cmat, d, len(quad_measures))
        self.theta_nominal = theta_nom
        self._build_nlp(quad_measures)
        x_nom = self._trajectory(theta_nom)
        self.w_nominal = self._initial_guess(theta_nom, x_nom)
        self.build_s = time.perf_counter() - t0

    def _road_samples(self) -> tuple[np.ndarray, np.ndarray]:
        """Road height (m) and velocity (m/s) at every collocation point, (K, d) each.
        Within the grid the points of one Radau offset are uniform: sampled fast."""
        sc, d = self.problem.scenario, self.grid.degree
        road = sc.make_road()
        z, v = np.empty((self.k, d)), np.empty((self.k, d))
        for j in range(d):
            x0, dx = sc.speed * self.t[0, j], sc.speed * self.h
            z[:, j] = road.sample(x0, dx, self.k)
            v[:, j] = sc.speed * road.sample_slope(x0, dx, self.k)
        return z, v

    def _point_function(self, quad_measures) -> ca.Function:
        """The model at one collocation point (:func:`point_function`) with this NLP's design."""
        return point_function(self.problem, self.scale_p, quad_measures, self.peak_names,
                              smoothing=self.smoothing if self.problem.nonlinear else None)

    def _state_scales(self, values: dict[str, float]) -> np.ndarray:
        """Peak |state| of a design (:func:`state_scales`)."""
        return state_scales(self.problem, values)

    def _initial_guess(self, theta: np.ndarray, x_phys: np.ndarray) -> np.ndarray:
        """Decision vector of a design and its collocation trajectory (running integrals filled in)."""
        k = self.k
        xs = x_phys / self.scale_x[:, None]
        w0 = self.pack(theta, xs, np.zeros((self.n_quad, k)))
        _, quad, _ = self._quad_fn(w0, self.parameters(None, theta))
        quad = np.asarray(quad)
        acc = np.cumsum(quad / self.aux_scale[:, None], axis=1)
        return self.pack(theta, xs, acc)

    @property
    def lbp(self) -> np.ndarray:
        """Lower bounds of the scaled design variables."""
        return np.array([self.problem.bounds[n][0] for n in self.problem.design]) / self.scale_p

    @property
    def ubp(self) -> np.ndarray:
        """Upper bounds of the scaled design variables."""
        return np.array([self.problem.bounds[n][1] for n in self.problem.design]) / self.scale_p

    def _build_interval(self, point, cmat, d, nq) -> None:
        self.interval = interval_function(point, cmat, self.bq, self.scale_x, d, len(self.problem.design))
        # a serial map: CasADi's 2-thread map gave the same iterates bit for bit and cost more
        # (a cold default solve, 24 iterations, at load 5: 7.0-7.7 s CPU against 5.1-5.3 s
        # serial; on a quiet machine nothing measurable, issue 9)
        self._map = self.interval.map(self.k)
        self.n_quad = nq

    def _inputs(self) -> ca.DM:
        """Road height, road velocity and interval length at every collocation point."""
        hrow = np.repeat(self.hk, self.grid.degree)[None, :]
        return ca.DM(np.vstack([self.road_z.reshape(1, -1), self.road_v.reshape(1, -1), hrow]))

    def _trajectory(self, theta_val: np.ndarray) -> np.ndarray:
        """Collocation states (nx, K*d) of a fixed design: one sparse linear solve,
        since the defects are linear in the states for fixed design variables."""
        k, nxv = self.k, self.nx * self.k * self.grid.degree
        np_, nq, nxc = self.block
        nb = np_ + nq + nxc
        w0 = self.pack(theta_val, np.zeros((self.nx, k * self.grid.degree)), np.zeros((nq, k)))
        g0, jm = self._jac_g(w0, self.parameters(None, theta_val))
        cols = (np.arange(k)[:, None] * nb + np_ + nq + np.arange(nxc)[None, :]).reshape(-1)
        # CasADi's sparse LU (CSparse) on the Jacobian it already holds: no scipy.sparse import
        a = jm[ca.Slice(0, nxv), cols.tolist()]
        sol = np.asarray(ca.solve(a, -g0[:nxv], "csparse")).reshape(-1)
        if self.problem.nonlinear:
            # the smoothed switches make the defects nonlinear in the states: Newton's method from
            # the first step (the Jacobian at the start), until the defects are ~1e-10 of a scale
            for _ in range(NEWTON_STEPS):
                w1 = self.pack(theta_val, sol.reshape(k * self.grid.degree, self.nx).T, np.zeros((nq, k)))
                g1, jm = self._jac_g(w1, self.parameters(None, theta_val))
                res = np.asarray(g1[:nxv]).reshape(-1)
                if np.abs(res).max() < NEWTON_TOL:
                    break
                a = jm[ca.Slice(0, nxv), cols.tolist()]
                sol = sol - np.asarray(ca.solve(a, ca.DM(res), "csparse")).reshape(-1)
        return (sol.reshape(k * self.grid.degree, self.nx).T) * self.scale_x[:, None]

    def _build_nlp(self, quad_measures) -> None:
        """The NLP, banded: every interval k carries its own block
        ``[theta_k, A_k, X_k]`` of design copies (chained by theta_k = theta_k-1),
        running integrals A_k and collocation states. Nothing couples all
        intervals at once, so derivative colouring and MUMPS stay cheap."""
        d, k = self.grid.degree, self.k
        np_ = len(self.problem.design)
        nq = self.n_quad
        nob = len(self.obj_names)
        nxc = self.nx * d
        nb = np_ + nq + nxc
        self.block = (np_, nq, nxc)
        w = ca.MX.sym("w", nb * k)
        wm = ca.reshape(w, nb, k)
        theta, acc, xcols = wm[:np_, :], wm[np_:np_ + nq, :], wm[np_ + nq:, :]
        npar = len(self.peak_names) + len(self.rms_names)
        par = ca.MX.sym("limits", npar)
        self.n_limits = npar
        pstart = ca.MX.sym("start", self.start_model.size(self.nx))
        t_eval = self.problem.scenario.duration_s
        quad_names = self.obj_names + self.rms_names
        self.aux_scale = quad_scales(self.problem, quad_names)
        xlast = xcols[(d - 1) * self.nx:, :]
        x_start = ca.vertcat(*self.start_model.evaluate(theta[:, 0], pstart, self.nx))
        starts = ca.horzcat(x_start / ca.DM(self.scale_x), xlast[:, :k - 1])
        xmat = ca.reshape(xcols, self.nx, k * d)
        defects, quad, path = self._map(starts, xmat, theta, self._inputs())
        self._quad_fn = ca.Function("grid_values", [w, ca.vertcat(par, pstart)], [defects, quad, path])
        qs = quad / ca.DM(np.repeat(self.aux_scale[:, None], k, axis=1))
        prev = ca.horzcat(ca.DM.zeros(nq, 1), acc[:, :k - 1])
        g_parts = [ca.vec(defects), ca.vec(theta[:, 1:] - theta[:, :k - 1]), ca.vec(acc - prev - qs)]
        n_eq = self.nx * d * k + np_ * (k - 1) + nq * k
        lbg, ubg = [np.zeros(n_eq)], [np.zeros(n_eq)]
        npts = self.k_eval * d
        for i, c in enumerate(self.peak_names):
            g_parts.append(ca.vec(path[i, :]) / par[i])
            # a one-sided peak (lift_off: +f / W) has no lower bound
            lbg.append(np.full(npts, -np.inf) if CONSTRAINTS[c].one_sided else -np.ones(npts))
            ubg.append(np.ones(npts))
        final = acc[:, k - 1] * ca.DM(self.aux_scale)
        vals = quad_values(quad_names, final, t_eval)
        for i in range(len(self.rms_names)):
            j = len(self.peak_names) + i
            m = CONSTRAINTS[self.rms_names[i]]
            if m.power == 2 and m.per_time:
                # mean square / limit^2 <= 1: no root, so the Hessian stays sparse
                g_parts.append(final[nob + i] / t_eval / par[j] ** 2)
            else:  # an integral (airborne_time: the time off the road) / limit <= 1
                total = final[nob + i] / t_eval if m.per_time else final[nob + i]
                g_parts.append(total / par[j] ** m.power)
            lbg.append(np.array([-np.inf]))
            ubg.append(np.ones(1))
        self.f_nom = max(self.problem.objective_value(self.problem.nominal), 1e-300)
        obj = objective_value(self.problem.objective, vals) / self.f_nom
        g = ca.vertcat(*g_parts)
        self.lbg, self.ubg = np.concatenate(lbg), np.concatenate(ubg)
        self.n_eq = n_eq
        self.nlp_variables = int(w.numel())
        self.nlp_constraints = int(g.numel())
        self._nlp = {"x": w, "f": obj, "g": g, "p": ca.vertcat(par, pstart)}
        self._callback_opts: dict = {}
        from ..execution.progress import ipopt_callback

        # always there, progress or not: it is where a Ctrl-C stops IPOPT (process.deferred).
        # Kept on self: CasADi holds only a reference to the callback object; every
        # solver of this NLP (cold, started, warm) reports through it
        self._callback = ipopt_callback(int(w.numel()), int(g.numel()), self.lbg, self.ubg,
                                        self._progress)
        self._callback_opts = {"iteration_callback": self._callback}
        self._solvers: dict[str, ca.Function] = {}
        self._jac_g = self._solver(self._first).get_function("nlp_jac_g")
        # the measures read the collocation points only, not the start state; the
        # parameter input is there because the grid map's outputs share its inputs
        self._measures = ca.Function("measures", [w, ca.vertcat(par, pstart)], [
            ca.vertcat(*[vals[n] for n in quad_names]) if quad_names else ca.MX(0, 1),
            ca.vertcat(*[ca.mmax(path[i, :] if CONSTRAINTS[c].one_sided else ca.fabs(path[i, :]))
                         for i, c in enumerate(self.peak_names)])
            if self.peak_names else ca.MX(0, 1)])
        self._quad_names = quad_names
        lb = np.concatenate([self.lbp, np.full(nq + nxc, -np.inf)])
        ub = np.concatenate([self.ubp, np.full(nq + nxc, np.inf)])
        self.lbw, self.ubw = np.tile(lb, k), np.tile(ub, k)

    def pack(self, theta: np.ndarray, states: np.ndarray, acc: np.ndarray) -> np.ndarray:
        """Decision vector from scaled design, scaled states (nx, K*d) and running integrals (nq, K)."""
        d, k = self.grid.degree, self.k
        xcols = states.reshape(self.nx, k, d).transpose(2, 0, 1).reshape(self.nx * d, k)
        blocks = np.vstack([np.repeat(theta[:, None], k, axis=1), acc, xcols])
        return blocks.T.reshape(-1)

    def theta_of(self, w: np.ndarray) -> np.ndarray:
        """Scaled design variables of a decision vector (first block)."""
        return np.asarray(w[:len(self.problem.design)], dtype=float)

    def start_fit(self, theta: np.ndarray) -> np.ndarray:
        """Start-state model parameters centred at scaled design ``theta`` (cached)."""
        c = self.start_model.centre(theta)
        key = c.tobytes()
        if key not in self._fits:
            self._fits[key] = self.start_model.fit(c)
        return self._fits[key]

    def parameters(self, limits: dict[str, float] | None, theta: np.ndarray | None = None) -> np.ndarray:
        """NLP parameter vector: ``limits`` (peak then r.m.s. constraints; ones if None),
        then the start-state model centred at ``theta`` (default the nominal design)."""
        names = self.peak_names + self.rms_names
        lim = np.ones(len(names)) if limits is None else np.array([limits[c] for c in names], dtype=float)
        centre = self.theta_nominal if theta is None else theta
        return np.concatenate([lim, self.start_fit(centre)])

    def limit_vector(self, limits: dict[str, float]) -> np.ndarray:
        """NLP parameter vector for ``limits``, with the start-state model at the nominal design."""
        return self.parameters(limits)

    def measure(self, w: np.ndarray) -> dict[str, float]:
        """Collocation values of the objective terms and constraints at ``w``."""
        q, pk = self._measures(w, self.parameters(None))
        out = dict(zip(self._quad_names, np.asarray(q).reshape(-1).tolist()))
        out.update(zip(self.peak_names, np.asarray(pk).reshape(-1).tolist()))
        return out

    def solve(self, limits: dict[str, float], w0: np.ndarray | None = None,
              lam_x0: np.ndarray | None = None, lam_g0: np.ndarray | None = None,
              start: np.ndarray | None = None) -> Solution:
        """Solve for ``limits``; warm-start from ``(w0, lam_x0, lam_g0)`` if given,
        or from ``start``, a good design's :meth:`guess`, with :data:`STARTED_OPTIONS`.

        The start-state model is centred at the start's design. While the
        solution lies farther than :data:`optimizer.solvers.start_state.RADIUS` from
        the centre, the model is re-centred there and the NLP solved again,
        warm from that solution (at most :data:`~optimizer.solvers.start_state.MAX_RECENTRES`
        times); iterations and wall time add up. The result depends only on the
        arguments, never on earlier solves.
        """
        if start is not None:
            w0 = start
        w = self.w_nominal if w0 is None else np.asarray(w0, dtype=float)
        warm = lam_x0 is not None and lam_g0 is not None
        lam = (lam_x0, lam_g0) if warm else None
        started = start is not None and not warm
        total_it, total_s = 0, 0.0
        centre = self.start_model.centre(self.theta_of(w))
        for attempt in range(MAX_RECENTRES + 1):
            res, stats, wall = self._solve_once(limits, w, lam, centre, started and attempt == 0)
            total_it += int(stats.get("iter_count", -1))
            total_s += wall
            w = np.asarray(res["x"]).reshape(-1)
            lam = (np.asarray(res["lam_x"]).reshape(-1), np.asarray(res["lam_g"]).reshape(-1))
            moved = np.max(np.abs(self.start_model.centre(self.theta_of(w)) - centre))
            ok = converged("ipopt", stats.get("return_status"))
            if not ok or moved <= RADIUS or attempt == MAX_RECENTRES:
                break
            centre = self.start_model.centre(self.theta_of(w))
        theta = self.theta_of(w)
        values = {n: float(theta[i] * self.scale_p[i]) for i, n in enumerate(self.problem.design)}
        meas = self.measure(w)
        lam_g = lam[1]
        activity = {}
        off = self.n_eq
        npts = self.k_eval * self.grid.degree
        for c in self.peak_names:
            activity[c] = float(np.abs(lam_g[off:off + npts]).sum())
            off += npts
        for c in self.rms_names:
            activity[c] = float(abs(lam_g[off]))
            off += 1
        self.last_centre = centre
        return Solution(success=converged("ipopt", stats.get("return_status")),
                        status=str(stats.get("return_status")), code=str(stats.get("return_status")),
                        values=values, measures=meas,
                        objective=self.problem.objective_value(meas),
                        iterations=total_it, wall_s=total_s, w=w,
                        lam_x=lam[0], lam_g=lam_g, constraint_activity=activity)

    def _solve_once(self, limits, w0, lam, centre, started=False):
        """One IPOPT run with the start-state model at ``centre``; (result, stats, wall s).

        With multipliers ``lam`` a warm start; else with ``started`` the
        :data:`STARTED_OPTIONS` of a good start without multipliers; else cold."""
        args = dict(x0=w0, lbx=self.lbw, ubx=self.ubw, lbg=self.lbg, ubg=self.ubg,
                    p=self.parameters(limits, centre))
        if lam is not None:
            args.update(lam_x0=lam[0], lam_g0=lam[1])
        solver = self._solver("warm" if lam is not None else "started" if started else "cold")
        t0 = time.perf_counter()
        with deferred():  # Ctrl-C stops IPOPT at its next iteration, then raises here
            res = solver(**args)
        check_interrupt()  # CasADi turns Ctrl-C into an IPOPT failure status: not a failure
        return res, solver.stats(), time.perf_counter() - t0

    @property
    def nlp(self) -> dict:
        """The NLP as CasADi expressions ``{"x", "f", "g", "p"}`` (decision vector,
        scaled objective, constraints, limit parameters), for special solves built
        on the same transcription (see :mod:`optimizer.solvers.methods`)."""
        return dict(self._nlp)

    def guess(self, values: dict[str, float]) -> np.ndarray:
        """Decision vector of the design ``values`` (tuned parameters, SI; clipped to
        the bounds) and its collocation trajectory: a primal start for :meth:`solve`."""
        full = {**self.problem.base, **values}
        theta = np.array([full[n] for n in self.problem.design]) / self.scale_p
        theta = np.clip(theta, self.lbp, self.ubp)
        return self._initial_guess(theta, self._trajectory(theta))

    def _solver(self, kind: str) -> ca.Function:
        """The IPOPT solver of kind ``kind`` (:data:`SOLVER_KINDS`), built on first use."""
        if kind not in self._solvers:
            self._solvers[kind] = ca.nlpsol(f"colloc_{kind}", "ipopt", self._nlp, {
                **IPOPT_OPTIONS, **SOLVER_KINDS[kind], **self._callback_opts})
        return self._solvers[kind]

    @property
    def solver(self) -> ca.Function:
        """The cold IPOPT solver of the NLP (built on first use)."""
        return self._solver("cold")

    def prepare(self, *kinds: str) -> None:
        """Build the solvers of ``kinds`` (:data:`SOLVER_KINDS`) now: before worker
        processes fork, so that they share one build instead of each making its own."""
        for kind in kinds:
            self._solver(kind)
