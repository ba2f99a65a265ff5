"""Stationary random-road statistics from a Lyapunov equation.

On an ISO 8608 road, ``Gd(n) = Gd(n0) (n/n0)^-2`` makes the road's vertical
velocity white noise with one-sided PSD ``G = 4 pi^2 n0^2 Gd(n0) V``
((m/s)^2/Hz), i.e. intensity ``q = G/2`` (m^2/s). Written relative to the
road (``x - xr`` for every position, which the model's invariance to a rigid
lift allows), the vehicle plus the Wk filter is a stable system driven by
that noise, and the long-run covariance ``P`` solves
``A P + P A^T + q B B^T = 0``. Every r.m.s. follows with no seed and no
simulation: the noise-free reference for tests and a fast objective.

The idealisation has no band limits. Outputs with a direct feed from road
velocity (the tyre force when ``bt > 0``) then have infinite variance, and
the tyre load converges slowly with the road's upper band limit, so a
band-limited simulated road shows a smaller tyre load r.m.s.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from . import weighting
from .road import ISO8608_GD0, N0
from .vehicle import VehicleModel

#: Names of the stationary r.m.s. values returned (SI units).
STATIONARY_KEYS = ("seat_wrms", "seat_acc_rms", "body_acc_rms",
                   "seat_defl_rms", "susp_defl_rms", "tire_defl_rms", "tire_load_rms")

_OUT = ("seat_acc", "body_acc", "seat_defl", "susp_defl", "tire_defl", "tire_force")


def velocity_intensity(road_class: str, speed: float) -> float:
    """Two-sided white-noise intensity ``q`` (m^2/s) of road velocity.

    Parameters
    ----------
    road_class : str
        ISO 8608 class ``"A"`` .. ``"H"``.
    speed : float
        Forward speed (m/s).
    """
    return 0.5 * 4.0 * math.pi ** 2 * N0 ** 2 * ISO8608_GD0[road_class] * speed


def augmented(model: VehicleModel, params: Mapping[str, Any]):
    """Relative-coordinate vehicle + the seat's Wk filter, driven by road velocity.

    Returns ``(A, B, C, D, names)``: batched (N, n, n), (N, n), (N, ny, n),
    (N, ny) with outputs ``names``; ``D`` is the direct feed from road
    velocity.
    """
    return _augmented(model, params, False)[:5]


def actuated(model: VehicleModel, params: Mapping[str, Any]):
    """:func:`augmented` with an actuator force d (N) between body and wheel as a second input:
    ``(A, B, C, D, names, Bd, Dd)``, ``Bd`` (N, n) its column of the state equation (the Wk
    filter's rows included: the occupant's acceleration may feel d directly) and ``Dd`` (N, ny) its
    direct feed into the outputs. The state is the vehicle's road-relative positions, its
    velocities and the 8 Wk filter states (:data:`models.vehicle.ACTUATOR_GAIN` reads it so)."""
    return _augmented(model, params, True)


def _augmented(model: VehicleModel, params: Mapping[str, Any], force: bool):
    ss = model.matrices(params, _OUT, force=force)
    nd, n, _ = ss.A.shape
    e = np.zeros(n)
    e[:model.ndof] = 1.0  # rigid lift of every mass with the road
    bw = ss.B1 - e
    dw = ss.D1
    af, bf, cf, df = weighting.statespace("wk")
    nf = af.shape[0]
    big = n + nf
    a = np.zeros((nd, big, big))
    b = np.zeros((nd, big))
    bd = np.zeros((nd, big))
    a[:, :n, :n] = ss.A
    b[:, :n] = bw
    if force:
        bd[:, :n] = ss.B2
    names = list(_OUT)
    c_rows = [ss.C[:, i] for i in range(len(_OUT))]
    d_rows = [dw[:, i] for i in range(len(_OUT))]
    dd_rows = [ss.D2[:, i] for i in range(len(_OUT))] if force else []
    for k, sig in enumerate(("seat_acc",)):
        i = _OUT.index(sig)
        sl = slice(n + k * nf, n + (k + 1) * nf)
        a[:, sl, :n] = bf[None, :, None] * ss.C[:, i][:, None, :]
        a[:, sl, sl] = af
        b[:, sl] = bf[None, :] * dw[:, i][:, None]
        if force:
            bd[:, sl] = bf[None, :] * ss.D2[:, i][:, None]
            dd_rows.append(df * ss.D2[:, i])
        cw = np.zeros((nd, big))
        cw[:, :n] = df * ss.C[:, i]
        cw[:, sl] = cf
        c_rows.append(cw)
        d_rows.append(df * dw[:, i])
        names.append(sig.replace("_acc", "_wacc"))
    c_full = np.zeros((nd, len(names), big))
    for i, row in enumerate(c_rows):
        c_full[:, i, :row.shape[-1]] = row
    out = (a, b, c_full, np.stack(d_rows, -1), tuple(names))
    return (*out, bd, np.stack(dd_rows, -1)) if force else out


def _output_variances(a: np.ndarray, b: np.ndarray, c: np.ndarray, q: float) -> np.ndarray:
    """Diagonal of ``C P C^T`` for every design, P from the Lyapunov equation.

    Vectorised by eigendecomposition, ``A = V L V^-1``: with ``b~ = V^-1 b``,
    ``P = V (q b~ b~^H / -(l_i + conj l_j)) V^H``. Designs whose eigenvectors
    are ill-conditioned, or that are not asymptotically stable, are solved
    (or marked NaN) one by one with Bartels-Stewart. Designs whose matrices
    overflowed (``mu = 1e-320``: ``1/mu`` is inf) are NaN.
    """
    finite = np.isfinite(a).all(axis=(1, 2)) & np.isfinite(b).all(axis=1) & np.isfinite(c).all(axis=(1, 2))
    if not finite.all():
        var = np.full((a.shape[0], c.shape[1]), np.nan)
        if finite.any():
            var[finite] = _output_variances(a[finite], b[finite], c[finite], q)
        return var
    lam, v = np.linalg.eig(a)
    stable = np.all(lam.real < 0, axis=1)
    with np.errstate(all="ignore"):
        try:
            vinv = np.linalg.inv(v)
        except np.linalg.LinAlgError:  # some design is exactly defective: all go one by one
            vinv = np.full_like(v, np.nan)
        cond = np.abs(v).sum(axis=1).max(axis=1) * np.abs(vinv).sum(axis=1).max(axis=1)
    fast = stable & np.isfinite(cond) & (cond < 1e8)
    var = np.full((a.shape[0], c.shape[1]), np.nan)
    if fast.any():
        lf, vf = lam[fast], v[fast]
        bt = np.einsum("nij,nj->ni", vinv[fast], b[fast])
        core = q * bt[:, :, None] * bt.conj()[:, None, :] / -(lf[:, :, None] + lf.conj()[:, None, :])
        cv = np.matmul(c[fast], vf)  # (N, ny, n)
        var[fast] = (np.matmul(cv, core) * cv.conj()).sum(axis=-1).real
    slow = np.flatnonzero(stable & ~fast)
    if slow.size:
        # deferred: scipy.linalg costs ~0.25 s to import and serves only ill-conditioned designs
        from scipy.linalg import solve_continuous_lyapunov
    for i in slow:
        pm = solve_continuous_lyapunov(a[i], -q * np.outer(b[i], b[i]))
        var[i] = np.einsum("ij,jk,ik->i", c[i], pm, c[i])
    return var


def stationary_rms(model: VehicleModel, params: Mapping[str, Any] | None,
                   road_class: str, speed: float) -> dict[str, np.ndarray]:
    """Long-run r.m.s. of the responses on an ISO 8608 road.

    Parameters
    ----------
    model : VehicleModel
        The vehicle.
    params : mapping
        Parameter overrides; arrays give one result per design.
    road_class : str
        ISO 8608 class A-H.
    speed : float
        Forward speed (m/s).

    Returns
    -------
    dict of ndarray
        :data:`STATIONARY_KEYS`: weighted and unweighted seat acceleration and
        unweighted body acceleration (m/s^2), seat and suspension deflection (m), tyre
        deflection (m) and dynamic tyre load (N). ``inf`` where a direct
        feed of white road velocity makes the variance unbounded.
    """
    p = model.params(params)
    a, b, c, d, names = augmented(model, p)
    q = velocity_intensity(road_class, speed)
    var = _output_variances(a, b, c, q)
    var = np.where(np.abs(d) > 0, np.inf, var)
    rms = np.sqrt(np.maximum(var, 0.0))
    col = {nm: rms[:, i] for i, nm in enumerate(names)}
    return {
        "seat_wrms": col["seat_wacc"], "seat_acc_rms": col["seat_acc"],
        "body_acc_rms": col["body_acc"],
        "seat_defl_rms": col["seat_defl"], "susp_defl_rms": col["susp_defl"],
        "tire_defl_rms": col["tire_defl"], "tire_load_rms": col["tire_force"],
    }
