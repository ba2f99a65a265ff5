"""The collocation NLP's state at t = 0 as a function of the design, without a lead-in grid.

The car starts rigidly lifted with the road at ``t = -lead_in_s`` and the Wk
filter at rest (as the simulator does); what the NLP needs from the lead-in
is only the state at t = 0: the vehicle states and the filter states. For a
fixed design that state is linear in the road, so the exact simulator gives it
(:func:`lead_in_states`, the vehicle and the continuous Wk cascade as one
linear system, stepped exactly for a first-order-hold road).

In the NLP it is a **local second-order model** of the design,
``x0(theta) = f0 + G d + sum_{i<=j} H_ij d_i d_j`` with ``d = theta - c``,
whose coefficients and centre ``c`` are NLP parameters (:class:`StartModel`).
They come from 1 + 2m + 2m(m - 1) exact propagations (33 for the four design
variables) by central differences of step :data:`STEP` around ``c``, so the
model equals the exact state at ``c`` and its gradient and curvature there to
``O(STEP^2)``. :meth:`optimizer.solvers.collocation.Transcription.solve` centres it at
the start, and re-centres it at the solution and solves again (warm) until
the solution lies within :data:`RADIUS` of the centre; there the model's
error is ``O(RADIUS^3)``.

Why not a global model: over the default bounds (0.5x-2x nominal) a quadratic
fitted to the exact start state misses by up to 3-7 times the state's own
spread over the box (measured on 300 random designs), because the lead-in
response is oscillatory in the design. A frozen nominal start state is not
acceptable either: the seat deflection is then off by 1.39% at the optimum.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

#: Central-difference step of the model's fit, in scaled design units (nominal = 1).
STEP = 0.01
#: A solution farther than this (scaled units, any variable) from the model's centre
#: is solved again with the model re-centred there.
RADIUS = 0.02
#: Most re-centred solves after the first one.
MAX_RECENTRES = 4


def lead_in_states(problem, values: dict[str, np.ndarray]) -> np.ndarray:
    """Exact state at t = 0 of N designs: vehicle states, then the Wk filter states.

    Parameters
    ----------
    problem : DesignProblem
        Model, fixed parameters and scenario.
    values : dict of ndarray, each (N,)
        Design variables (SI).

    Returns
    -------
    ndarray, shape (N, nstates + 8)
        Physical states (m, m/s, and the filter's scaled states in m/s^2 and m/s^3
        units of the seat acceleration), as in the collocation NLP.
    """
    from qcar.models import weighting
    from qcar.models.linear import propagate
    from qcar.models.vehicle import StateSpace

    model, sc = problem.model, problem.scenario
    p = dict(problem.base)
    p.update({k: np.asarray(v, dtype=float) for k, v in values.items()})
    if problem.nonlinear:
        return _nonlinear_lead_in(problem, p)
    ss = model.matrices(p, ("seat_acc",))
    af, bf, _, _ = weighting.statespace("wk")
    nd, n, _ = ss.A.shape
    nf = af.shape[0]
    a = np.zeros((nd, n + nf, n + nf))
    a[:, :n, :n] = ss.A
    a[:, n:, :n] = bf[None, :, None] * ss.C[:, 0, None, :]  # the filter reads the seat acceleration
    a[:, n:, n:] = af
    b0 = np.concatenate([ss.B0, bf[None, :] * ss.D0[:, :1]], axis=1)
    b1 = np.concatenate([ss.B1, bf[None, :] * ss.D1[:, :1]], axis=1)
    eye = np.broadcast_to(np.eye(n + nf), (nd, n + nf, n + nf)).copy()
    zero = np.zeros((nd, n + nf))
    aug = StateSpace(a, b0, b1, eye, zero, zero.copy(), tuple(f"x{i}" for i in range(n + nf)))
    u = sc.road_samples()[:sc.lead_steps + 1]
    z0, v0 = sc.start_road()
    x0 = np.zeros((nd, n + nf))
    x0[:, :model.ndof] = z0  # every mass at the road height, moving with the road
    x0[:, model.ndof:n] = v0
    return propagate(aug, u, sc.dt, x0)[:, :, -1]


def _nonlinear_lead_in(problem, p: dict) -> np.ndarray:
    """:func:`lead_in_states` of a nonlinear car: the vehicle states by the event-located exact
    stepper (:func:`models.nonlinear.lead_in_state`), the Wk filter's by its exact first-order-hold
    step driven by the sampled seat acceleration (the samples the verifier weights)."""
    from qcar.models import weighting
    from qcar.models.linear import propagate
    from qcar.models.nonlinear import lead_in_state
    from qcar.models.vehicle import StateSpace

    x0, acc = lead_in_state(problem.model, p, problem.scenario)
    af, bf, _, _ = weighting.statespace("wk")
    nf = af.shape[0]
    filt = StateSpace(af[None], bf[None], np.zeros((1, nf)), np.eye(nf)[None], np.zeros((1, nf)),
                      np.zeros((1, nf)), tuple(f"z{i}" for i in range(nf)))
    zf = np.stack([propagate(filt, a, problem.scenario.dt, np.zeros((1, nf)))[0, :, -1] for a in acc])
    return np.concatenate([x0, zf], axis=1)


@dataclass(frozen=True)
class StartModel:
    """Second-order model of the start state in the scaled design ``theta``.

    Attributes
    ----------
    problem : DesignProblem
        The problem (design variables, scenario).
    scale_p : ndarray
        Scale of each design variable (SI per scaled unit).
    """

    problem: object
    scale_p: np.ndarray

    @property
    def m(self) -> int:
        """Number of design variables."""
        return len(self.problem.design)

    @property
    def pairs(self) -> list[tuple[int, int]]:
        """Monomials ``d_i d_j`` (i <= j) of the quadratic part, in order."""
        return [(i, j) for i in range(self.m) for j in range(i, self.m)]

    def size(self, nx: int) -> int:
        """Length of the parameter vector for ``nx`` states."""
        return self.m + nx * (1 + self.m + len(self.pairs))

    def centre(self, theta: np.ndarray) -> np.ndarray:
        """The expansion point for ``theta``: at least :data:`STEP` from zero, so
        that every stencil design is physical (no negative stiffness or damping)."""
        return np.maximum(np.asarray(theta, dtype=float), STEP)

    def fit(self, theta: np.ndarray) -> np.ndarray:
        """Parameter vector ``[c, f0, G, H]`` of the model centred at ``theta``."""
        c = self.centre(theta)
        m = self.m
        pts = [c]
        for i in range(m):
            for s in (1.0, -1.0):
                q = c.copy()
                q[i] += s * STEP
                pts.append(q)
        for i, j in itertools.combinations(range(m), 2):
            for si, sj in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
                q = c.copy()
                q[i] += si * STEP
                q[j] += sj * STEP
                pts.append(q)
        pts = np.array(pts)
        vals = {n: pts[:, i] * self.scale_p[i] for i, n in enumerate(self.problem.design)}
        x = lead_in_states(self.problem, vals)  # (P, nx)
        f0 = x[0]
        plus, minus = x[1:1 + 2 * m:2], x[2:2 + 2 * m:2]
        grad = (plus - minus) / (2 * STEP)  # (m, nx)
        hess = {}
        for i in range(m):
            hess[(i, i)] = 0.5 * (plus[i] - 2 * f0 + minus[i]) / STEP ** 2
        off = 1 + 2 * m
        for i, j in itertools.combinations(range(m), 2):
            pp, pm, mp, mm = x[off:off + 4]
            hess[(i, j)] = (pp - pm - mp + mm) / (4 * STEP ** 2)
            off += 4
        h = np.array([hess[ij] for ij in self.pairs])  # (npairs, nx)
        return np.concatenate([c, f0, grad.T.reshape(-1), h.T.reshape(-1)])

    def evaluate(self, theta, params, nx: int):
        """The model's start state (physical, ``nx`` values) at ``theta`` for parameter
        vector ``params``: NumPy arrays or CasADi symbols alike."""
        m, npairs = self.m, len(self.pairs)
        c = params[0:m]
        f0 = params[m:m + nx]
        g0 = m + nx
        h0 = g0 + nx * m
        d = [theta[i] - c[i] for i in range(m)]
        out = []
        for r in range(nx):
            v = f0[r]
            for i in range(m):
                v = v + params[g0 + r * m + i] * d[i]
            for k, (i, j) in enumerate(self.pairs):
                v = v + params[h0 + r * npairs + k] * d[i] * d[j]
            out.append(v)
        return out
