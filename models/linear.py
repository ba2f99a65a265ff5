"""Exact time stepping of the linear quarter-car models, many designs at once.

For fixed parameters the models are linear and time-invariant, so each step
is the exact solution for a road height that is linear between samples
(first-order hold): no integration error beyond that hold.

Method. A tyre damper ``bt`` feeds road *velocity* into the state equation;
the shifted state ``xi = x - B1 xr`` removes it (``xi' = A xi + (A B1 + B0) xr``).
The system is then diagonalised per design, ``A = V diag(lam) V^-1``, and
every mode follows the scalar recurrence
``eta[k+1] = exp(lam h) eta[k] + beta (g1 u[k] + g2 (u[k+1] - u[k]))``,
vectorised over designs and modes; of each complex-conjugate pair only one
mode is propagated (its partner is its conjugate), and the outputs of a block
of steps are one batched product with the modal history. Designs whose eigenvectors are
ill-conditioned (near-defective, e.g. an undamped seat with k1 = 0) fall back
to the matrix-exponential form of the same first-order hold.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import weighting
from .scenario import Scenario
from .vehicle import OUTPUTS, StateSpace, VehicleModel

COND_LIMIT = 1e8
BLOCK = 128  # time steps per block of the modal recurrence
SUB = 256  # designs per modal sub-batch: a block's modal history (~3 MB) stays in cache
CHUNK = 256  # designs per batch: bounds memory


@dataclass
class Simulation:
    """Simulated response of N designs on one scenario.

    Attributes
    ----------
    t : ndarray, shape (T,)
        Time (s), 0 .. duration.
    road : ndarray, shape (T,)
        Road height under the tyre (m).
    signals : dict of ndarray, each (N, T)
        Outputs named as :data:`models.vehicle.OUTPUTS`, plus ``seat_wacc`` and
        (when ``body_acc`` is among the outputs) ``body_wacc``: the ISO 2631-1
        Wk-weighted seat and body accelerations (m/s^2); with an actuator force,
        ``actuator_force`` (N).
    params : dict
        Parameter values used (scalars or (N,) arrays).
    """

    t: np.ndarray
    road: np.ndarray
    signals: dict[str, np.ndarray]
    params: dict[str, Any]
    model: VehicleModel
    scenario: Scenario
    static_load: np.ndarray = field(default=None)

    @property
    def n_designs(self) -> int:
        """Number of designs N."""
        return next(iter(self.signals.values())).shape[0]


def _foh_gains(lam: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """exp(lam h), and the hold integrals g1 = int_0^h e^(lam s) ds,
    g2 = int_0^h e^(lam (h - s)) s/h ds, with series near lam = 0."""
    z = lam * h
    phi = np.exp(z)
    small = np.abs(z) < 1e-4
    zs = np.where(small, 1.0, z)
    g1 = np.where(small, h * (1 + z / 2 + z ** 2 / 6), (phi - 1) / zs * h)
    g2 = np.where(small, h * (0.5 + z / 6 + z ** 2 / 24), (phi - 1 - zs) / zs ** 2 * h)
    return phi, g1, g2


def _slots(lam, beta, eta, cv):
    """Keep one mode of each complex-conjugate pair (weight 2) and the real modes (weight 1).

    The dropped partner evolves as the conjugate of the kept one, so
    ``Re(c v eta)`` summed over both is twice the kept mode's. Returns
    ``(lam, beta, eta, cvw)`` with ``S = max`` slots per design (unused slots
    are zero) and the weighted output coefficients ``cvw`` (N, ny, S).
    """
    keep = lam.imag >= 0
    order = np.argsort(~keep, axis=1, kind="stable")
    s = int(keep.sum(axis=1).max())
    idx = order[:, :s]
    used = np.take_along_axis(keep, idx, 1)
    lam_s = np.take_along_axis(lam, idx, 1)
    w = np.where(used, np.where(lam_s.imag > 0, 2.0, 1.0), 0.0)
    beta = np.where(used, np.take_along_axis(beta, idx, 1), 0)
    eta = np.where(used, np.take_along_axis(eta, idx, 1), 0)
    lam_s = np.where(used, lam_s, 0)
    cvw = np.take_along_axis(cv, idx[:, None, :], 2) * w[:, None, :]
    return lam_s, beta, eta, cvw


def _modal(a, bz, cz, xi0, u, h, d0, d1, slope, out, rows):
    """Modal propagation of the well-conditioned designs into ``out`` (:class:`_Out`) at
    ``rows[i]``: ``C xi + d0 u (+ d1 slope)`` for every design the modal form serves;
    returns the mask of those designs.
    """
    lam, v = np.linalg.eig(a)
    with np.errstate(all="ignore"):
        cond = np.linalg.cond(v)
    ok = np.isfinite(cond) & (cond < COND_LIMIT)
    if not ok.any():
        return ok
    sel = np.flatnonzero(ok)
    two = u.ndim == 2  # a road per design
    for lo in range(0, sel.size, SUB):
        ii = sel[lo:lo + SUB]
        _modal_part(lam[ii], v[ii], bz[ii], cz[ii], xi0[ii], u[ii] if two else u, h, d0[ii],
                    None if d1 is None else d1[ii], slope[ii] if two and slope is not None else slope,
                    out, rows[ii])
    return ok


def _modal_part(lam, v, bz, cz, xi0, u, h, d0, d1, slope, out, rows):
    """One sub-batch of :func:`_modal`.

    Each kept mode runs ``eta[k+1] = phi eta[k] + p u[k] + r u[k+1]``, computed
    as ``zeta = eta - r u`` with ``zeta[k+1] = phi zeta[k] + (phi r + p) u[k]``;
    the ``r u`` part joins the road feedthrough. The outputs of a time block are
    one batched product of ``[coef | d0' | d1]`` with ``[Re zeta, Im zeta, u, slope]``
    written straight into the output (no full-size temporaries); before ``out.start``
    the product has only the rows ``out.whole``. ``u`` and ``slope`` are (T,), one road
    for every design, or (N, T), a road per design (the same operations on each
    design's samples).
    """
    two = u.ndim == 2
    vinv = np.linalg.inv(v)
    beta = np.einsum("nij,nj->ni", vinv, bz)
    eta = np.einsum("nij,nj->ni", vinv, xi0.astype(complex))
    cv = np.matmul(cz, v)  # (N, ny, n)
    lam, beta, eta, cvw = _slots(lam, beta, eta, cv)
    nd, ns = lam.shape
    phi, g1, g2 = _foh_gains(lam, h)
    p, r = beta * (g1 - g2), beta * g2
    q = phi * r + p
    zeta = eta - r * (u[:, :1] if two else u[0])
    extra = 1 if d1 is None else 2
    ny = cz.shape[1]
    coef = np.empty((nd, ny, 2 * ns + extra))
    coef[:, :, 0:2 * ns:2] = cvw.real
    coef[:, :, 1:2 * ns:2] = -cvw.imag
    coef[:, :, 2 * ns] = d0 + np.einsum("nys,ns->ny", cvw, r).real
    if d1 is not None:
        coef[:, :, 2 * ns + 1] = d1
    nt = u.shape[-1]
    blk = BLOCK
    if two:  # padded: the last block may overrun; time first for the force products
        up = np.concatenate([u, np.repeat(u[:, -1:], blk, axis=1)], axis=1).T[:, :, None]
    else:
        up = np.concatenate([u, np.full(blk, u[-1])])[:, None, None]
    # the modal history of a block, laid out (design, coefficient, step) as the batched product
    # reads it: contiguous, so each design's product is one BLAS call on packed operands
    hist = np.empty((nd, 2 * ns + extra, blk))
    zc = np.empty((blk + 1, nd, ns), dtype=complex)  # complex modal states of a block
    force = np.empty((blk, nd, ns), dtype=complex)
    part = np.ascontiguousarray(coef[:, list(out.product_rows)]) if out.start else None
    contiguous = bool(np.all(np.diff(rows) == 1))
    at = slice(rows[0], rows[-1] + 1) if contiguous else rows  # a slice: products written in place
    k0 = 0
    while k0 < nt:
        nb = min(blk, nt - k0)
        np.multiply(up[k0:k0 + blk], q, out=force)
        zc[0] = zeta
        for j in range(nb):
            np.multiply(phi, zc[j], out=zc[j + 1])
            zc[j + 1] += force[j]
        hist[:, :2 * ns, :nb] = zc[:nb].view(float).reshape(nb, nd, 2 * ns).transpose(1, 2, 0)
        hist[:, 2 * ns, :nb] = u[..., k0:k0 + nb]
        if d1 is not None:
            hist[:, 2 * ns + 1, :nb] = slope[..., k0:k0 + nb]
        hb = hist[:, :, :nb]
        if k0 + nb <= out.start:  # wholly before ``start``: the rows of the history only
            out.put(at, k0, part, hb, history=True)
        else:
            out.put(at, k0, coef, hb)
        zeta = zc[nb].copy()
        k0 += nb


def _product(coef: np.ndarray, hb: np.ndarray, y: np.ndarray, rows, cols: slice) -> None:
    """``y[rows, :, cols] = coef @ hb``, in place when ``rows`` is a slice."""
    if isinstance(rows, slice):
        np.matmul(coef, hb, out=y[rows, :, cols])
    else:
        y[rows, :, cols] = np.matmul(coef, hb)


class Workspace:
    """Output buffers that one caller reuses from batch to batch.

    A batch's outputs are tens of MB: allocated afresh, every page of them is a
    page fault the kernel must zero (a quarter of a metrics batch's CPU time).
    A caller that is done with one batch's signals before it simulates the next
    (:func:`models.metrics.evaluate`) passes the same workspace to each
    :func:`simulate`; the signals returned live in its buffers until the next use.
    Not for sharing between threads.
    """

    def __init__(self) -> None:
        self._flat: dict[str, np.ndarray] = {}

    def array(self, name: str, shape: tuple[int, ...]) -> np.ndarray:
        """An uninitialised float array of ``shape`` in buffer ``name`` (grown when needed)."""
        size = int(np.prod(shape))
        flat = self._flat.get(name)
        if flat is None or flat.size < size:
            flat = self._flat[name] = np.empty(size)
        return flat[:size].reshape(shape)


class _Out:
    """Where the stepper writes: every output row from sample ``start`` on (``tail``,
    (N, ny, T - start)) and, before it, only the rows ``whole`` (``history``,
    (N, len(whole), start)). With ``start = 0`` the tail is the whole record."""

    def __init__(self, nd: int, ny: int, nt: int, start: int = 0, whole: tuple[int, ...] = (),
                 workspace: Workspace | None = None) -> None:
        self.start, self.whole = start, tuple(whole)
        # the rows of the products before ``start``: at least two, since numpy computes a
        # one-row product as a matrix-vector one (other bits) and every row as a matrix product
        self.product_rows = self.whole + tuple(i for i in range(ny) if i not in self.whole)[
            :max(0, min(2, ny) - len(self.whole))]
        shapes = {"tail": (nd, ny, nt - start), "history": (nd, len(self.whole), start)}
        new = workspace.array if workspace is not None else (lambda _, shape: np.empty(shape))
        self.tail, self.history = (new(k, v) for k, v in shapes.items())

    def put(self, rows, k0: int, coef: np.ndarray, hb: np.ndarray, history: bool = False) -> None:
        """The product ``coef @ hb`` of samples ``k0 .. k0 + nb`` for designs ``rows`` (a slice
        or indices), in place where it can: ``history`` when the block lies wholly before
        ``start`` (``coef`` has the rows :attr:`product_rows` only), else every row."""
        nb = hb.shape[-1]
        if history and len(self.product_rows) > len(self.whole):  # a filler row: dropped
            self.history[rows, :, k0:k0 + nb] = np.matmul(coef, hb)[:, :len(self.whole)]
        elif history:
            _product(coef, hb, self.history, rows, slice(k0, k0 + nb))
        elif k0 >= self.start:
            _product(coef, hb, self.tail, rows, slice(k0 - self.start, k0 + nb - self.start))
        else:
            self.values(rows, k0, np.matmul(coef, hb))

    def values(self, rows, k0: int, yb: np.ndarray) -> None:
        """Every row of samples ``k0 .. k0 + nb``, split at ``start``."""
        cut = min(max(self.start - k0, 0), yb.shape[-1])
        if cut:
            self.history[rows, :, k0:k0 + cut] = yb[:, list(self.whole), :cut]
        if cut < yb.shape[-1]:
            self.tail[rows, :, k0 + cut - self.start:k0 + yb.shape[-1] - self.start] = yb[:, :, cut:]

    def nan(self, rows: np.ndarray) -> None:
        """No response for designs ``rows`` (their matrices overflowed)."""
        self.tail[rows] = np.nan
        self.history[rows] = np.nan


def _dense(a, bz, cz, xi0, u, h):
    """First-order-hold step by matrix exponential (fallback path)."""
    # deferred: scipy.linalg costs ~0.25 s to import and only near-defective designs get here
    from scipy.linalg import expm

    nd, n, _ = a.shape
    m = np.zeros((nd, n + 2, n + 2))
    m[:, :n, :n] = a * h
    m[:, :n, n] = bz * h
    m[:, n, n + 1] = 1.0
    e = expm(m)
    phi, g1, g2 = e[:, :n, :n], e[:, :n, n], e[:, :n, n + 1]
    x = xi0.copy()
    nt = u.shape[-1]
    uk = u.T[:, :, None] if u.ndim == 2 else u  # (T, N, 1): a road per design
    hist = np.empty((nt, nd, n))
    hist[0] = x
    for k in range(nt - 1):
        x = np.einsum("nij,nj->ni", phi, x) + g1 * uk[k] + g2 * (uk[k + 1] - uk[k])
        hist[k + 1] = x
    return np.einsum("nij,tnj->nit", cz, hist)


def propagate(ss: StateSpace, u: np.ndarray, dt: float, x0: np.ndarray) -> np.ndarray:
    """Outputs of ``ss`` for road samples ``u`` from initial state ``x0``.

    Parameters
    ----------
    ss : StateSpace
        Batched model matrices.
    u : ndarray, shape (T,) or (N, T)
        Road height (m) at each sample, linear in between: one road for every
        design, or a road per design.
    dt : float
        Sample step (s).
    x0 : ndarray, shape (N, n)
        State at the first sample.

    Returns
    -------
    ndarray, shape (N, ny, T)
        Every output of ``ss`` at every sample; the road-velocity feedthrough
        ``D1`` uses the sampled road slope (``numpy.gradient``).
    """
    return propagate_from(ss, u, dt, x0)[0]


def propagate_from(ss: StateSpace, u: np.ndarray, dt: float, x0: np.ndarray, start: int = 0,
                   whole: tuple[int, ...] = (), workspace: Workspace | None = None
                   ) -> tuple[np.ndarray, np.ndarray]:
    """:func:`propagate`, every output from sample ``start`` on and only the rows ``whole`` before it.

    A simulator's lead-in is needed only for the history of the signals it
    weights: the other outputs' products and storage are skipped there. Every
    value is the same arithmetic as :func:`propagate`'s (the same bits). With a
    :class:`Workspace` the two arrays are its buffers.

    Returns
    -------
    tail : ndarray, shape (N, ny, T - start)
        Every output at samples ``start ..``.
    history : ndarray, shape (N, len(whole), start)
        Outputs ``whole`` at samples ``.. start - 1``.
    """
    nd, ny = ss.A.shape[0], ss.C.shape[1]
    two = u.ndim == 2  # a road per design
    out = _Out(nd, ny, u.shape[-1], start, whole, workspace)
    slope = np.gradient(u, dt, axis=-1) if np.any(ss.D1) else None
    for lo in range(0, nd, CHUNK):
        sl = slice(lo, lo + CHUNK)
        a, b1, c = ss.A[sl], ss.B1[sl], ss.C[sl]
        rows = np.arange(lo, lo + a.shape[0])
        uc, sc = (u[sl], None if slope is None else slope[sl]) if two else (u, slope)
        with np.errstate(all="ignore"):
            bz = np.einsum("nij,nj->ni", a, b1) + ss.B0[sl]
            d0 = np.einsum("nij,nj->ni", c, b1) + ss.D0[sl]
        xi0 = x0[sl] - b1 * (uc[:, :1] if two else u[0])
        d1 = ss.D1[sl] if slope is not None else None
        # a design whose matrices overflowed (mu = 1e-320: 1/mu is inf) has no response: NaN
        # outputs, which the callers report as a metric that is not finite (exit 1)
        fin = (np.isfinite(a).all(axis=(1, 2)) & np.isfinite(c).all(axis=(1, 2)) & np.isfinite(bz).all(axis=1)
               & np.isfinite(d0).all(axis=1) & np.isfinite(xi0).all(axis=1))
        if d1 is not None:
            fin &= np.isfinite(d1).all(axis=1)
        if not fin.all():
            out.nan(rows[~fin])
            if not fin.any():
                continue
            a, bz, c, xi0, d0, rows = a[fin], bz[fin], c[fin], xi0[fin], d0[fin], rows[fin]
            d1 = None if d1 is None else d1[fin]
            if two:
                uc, sc = uc[fin], None if sc is None else sc[fin]
        ok = _modal(a, bz, c, xi0, uc, dt, d0, d1, sc, out, rows)
        if not ok.all():
            bad = ~ok
            ub = uc[bad] if two else uc
            yb = _dense(a[bad], bz[bad], c[bad], xi0[bad], ub, dt)
            yb += d0[bad][:, :, None] * (ub[:, None, :] if two else ub)
            if sc is not None:
                sb = sc[bad] if two else sc
                yb += d1[bad][:, :, None] * (sb[:, None, :] if two else sb)
            out.values(rows[bad], 0, yb)
    return out.tail, out.history


def _force_response(model: VehicleModel, p, outputs, ss: StateSpace, force: np.ndarray, n: int,
                    dt: float) -> np.ndarray:
    """Outputs (N, ny, T) of the actuator force alone, from rest (the exact first-order hold)."""
    nd = ss.A.shape[0]
    rows = np.atleast_2d(force)
    if rows.shape[1] != n or rows.shape[0] not in (1, nd):
        raise ValueError(f"force must have {n} samples (lead-in included) for 1 or {nd} designs, "
                         f"got shape {force.shape}")
    withf = model.matrices(p, tuple(outputs), force=True)  # the force's columns, B2 and D2
    bf, df = withf.B2, withf.D2
    zero = np.zeros_like(bf)
    out = np.empty((nd, len(outputs), n))
    for i in range(nd):  # the stepper takes one input series shared by its designs
        j = i if rows.shape[0] == nd else 0
        one = StateSpace(ss.A[i:i + 1], bf[i:i + 1], zero[i:i + 1], ss.C[i:i + 1], df[i:i + 1],
                         np.zeros_like(df[i:i + 1]), tuple(outputs))
        out[i] = propagate(one, rows[j], dt, zero[i:i + 1])[0]
    return out


def simulate(model: VehicleModel, params: Mapping[str, Any] | None = None,
             scenario: Scenario | None = None, outputs: tuple[str, ...] = OUTPUTS,
             road_samples: np.ndarray | None = None, force: np.ndarray | None = None,
             workspace: Workspace | None = None) -> Simulation:
    """Simulate one or many designs over a scenario.

    Parameters
    ----------
    model : VehicleModel
        ``SEAT3`` or ``QC2``.
    params : mapping, optional
        Overrides of the nominal parameters (SI); an entry may be an array of
        N values to simulate N designs at once.
    scenario : Scenario, optional
        Road, speed, duration and sampling; default the paper's.
    outputs : tuple of str
        Which signals to compute (all by default).
    road_samples : ndarray, optional
        Precomputed :meth:`Scenario.road_samples`, to share across batches.
    force : ndarray, shape (T_all,) or (N, T_all), optional
        Actuator force d (N) between body and wheel (``-d`` on the body, ``+d`` on
        the wheel) at every sample of :meth:`Scenario.grid`, lead-in included, held
        linear between samples (first-order hold, like the road); one row for every
        design or one per design. Stepped exactly by superposition: the car is
        linear, so its response to the force is added to its response to the road.
    workspace : Workspace, optional
        Buffers to reuse for the outputs (the unweighted signals then live in
        them until the workspace's next use).

    Returns
    -------
    Simulation
        Signals for 0 <= t <= duration; the lead-in is discarded. The car
        starts settled at the road height, moving with the road, at t = -lead_in_s.
    """
    scenario = scenario or Scenario()
    p = model.params(params)
    u = scenario.road_samples() if road_samples is None else road_samples
    want = tuple(dict.fromkeys(outputs + ("seat_acc", "body_acc")))
    ss = model.matrices(p, want)
    nd = ss.A.shape[0]
    n = model.ndof
    z0, v0 = scenario.start_road()
    x0 = np.zeros((nd, model.nstates))
    x0[:, :n] = z0  # every mass at the road height, moving with the road
    x0[:, n:] = v0
    lead = scenario.lead_steps
    # of the lead-in only the weighted signals' history is used: the other outputs start at t = 0
    weighted = (ss.row("seat_acc"),) + ((ss.row("body_acc"),) if "body_acc" in outputs else ())
    tail, history = propagate_from(ss, u, scenario.dt, x0, lead, weighted, workspace)
    if force is not None:  # the car is linear: the force's response from rest is added
        yf = _force_response(model, p, want, ss, np.asarray(force, dtype=float), u.size, scenario.dt)
        tail += yf[:, :, lead:]
        history += yf[:, list(weighted), :lead]
    sig = {name: tail[:, i] for i, name in enumerate(want) if name in outputs}
    if force is not None:  # the force itself, as a signal of the record (N)
        sig["actuator_force"] = np.broadcast_to(np.atleast_2d(force)[:, lead:], (nd, u.size - lead)).copy()

    def record(j: int) -> np.ndarray:  # a weighted signal's whole record, lead-in included
        return np.concatenate([history[:, j], tail[:, weighted[j]]], axis=1)

    # the weighting starts at rest at -lead_in_s, like the collocation's Wk states;
    # the discarded lead-in absorbs the FFT's wrap-round, so it needs less padding
    hist = lead * scenario.dt
    sig["seat_wacc"] = weighting.apply(record(0), scenario.dt, "wk", hist)[:, lead:]
    if "body_acc" in outputs:  # a third of a batch's cost: only when the body is asked for
        sig["body_wacc"] = weighting.apply(record(1), scenario.dt, "wk", hist)[:, lead:]
    t = scenario.grid()[lead:]
    return Simulation(t=t, road=u[lead:], signals=sig, params=p, model=model, scenario=scenario,
                      static_load=np.broadcast_to(model.static_wheel_load(p), (nd,)).astype(float))


def simulate_seeds(model: VehicleModel, params: Mapping[str, Any] | None, scenario: Scenario,
                   seeds: list[int], outputs: tuple[str, ...] = OUTPUTS) -> Simulation:
    """Every design of ``params`` on the road of each of ``seeds``, in one batch.

    The same numbers as one :func:`simulate` per seed (each design's samples go
    through the same operations), with one time loop instead of one per seed.

    Parameters
    ----------
    model : VehicleModel
        The vehicle.
    params : mapping, optional
        As :func:`simulate`: N designs (arrays of N values) or one.
    scenario : Scenario
        The scenario; its seed is replaced by each of ``seeds``.
    seeds : list of int
        The road seeds (S of them).
    outputs : tuple of str
        Which signals to compute.

    Returns
    -------
    Simulation
        ``S N`` rows, seed-major: design ``j`` on ``seeds[i]`` is row ``i N + j``;
        ``road`` is (S N, T), each row's own road; ``scenario`` the first seed's.
    """
    from dataclasses import replace

    p = model.params(params)
    nd = max([np.size(v) for v in p.values() if np.ndim(v)], default=1)
    cases = [replace(scenario, seed=s) for s in seeds]
    roads = np.repeat(np.stack([c.road_samples() for c in cases]), nd, axis=0)  # (S N, T)
    starts = np.repeat(np.array([c.start_road() for c in cases]), nd, axis=0)  # (S N, 2)
    tiled = {k: np.tile(np.broadcast_to(np.asarray(v, float), (nd,)), len(seeds)) if np.ndim(v) else v
             for k, v in p.items()}
    want = tuple(dict.fromkeys(outputs + ("seat_acc", "body_acc")))
    ss = model.matrices(tiled, want)
    n = model.ndof
    x0 = np.zeros((ss.A.shape[0], model.nstates))
    x0[:, :n] = starts[:, :1]  # every mass at its road's height, moving with it
    x0[:, n:] = starts[:, 1:]
    lead = scenario.lead_steps
    weighted = (ss.row("seat_acc"),) + ((ss.row("body_acc"),) if "body_acc" in outputs else ())
    tail, history = propagate_from(ss, roads, scenario.dt, x0, lead, weighted)
    sig = {name: tail[:, i] for i, name in enumerate(want) if name in outputs}
    hist = lead * scenario.dt
    for j, name in enumerate(("seat_wacc", "body_wacc")[:len(weighted)]):
        record = np.concatenate([history[:, j], tail[:, weighted[j]]], axis=1)
        sig[name] = weighting.apply(record, scenario.dt, "wk", hist)[:, lead:]
    return Simulation(t=scenario.grid()[lead:], road=roads[:, lead:], signals=sig, params=tiled, model=model,
                      scenario=cases[0], static_load=np.broadcast_to(model.static_wheel_load(tiled),
                                                                    (ss.A.shape[0],)).astype(float))
