"""The active LQR suspension: its gain and its stationary values on ISO 8608 roads.

The plant is the vehicle written relative to the road plus the seat's Wk filter
(:func:`models.stationary.actuated`, the Lyapunov statistic's own matrices), with two inputs:
the white road velocity ``w`` and the actuator force ``d`` (N; ``-d`` on the body, ``+d`` on the
wheel, in parallel with ``k2`` and ``b2``). The state ``z`` is the positions minus the road
height, the velocities and the 8 filter states. The cost is

    J = E[a_w^2 + w_susp (x2 - x3)^2 + w_tire (f_tire / W)^2 + w_force d^2]

with ``a_w`` the Wk-weighted occupant acceleration and ``f_tire`` the dynamic tyre force. On the
2-DOF car the occupant rides the body, whose acceleration d moves directly, so d drives the Wk
filter's states (``B_force`` has filter rows); Wk has no direct feed, so no output of the cost
feeds d through and the cross term ``N`` below is 0 for these cars (it is kept general).
Writing each output ``y_i = C_i z + D_i d`` (the road-velocity feeds drop out: they add a
constant to J), ``Q = sum w_i C_i^T C_i``, ``N = sum w_i C_i^T D_i``, ``R = w_force + sum w_i
D_i^2``, and the gain ``K = R^-1 (B^T P + N^T)`` with P from scipy's
``solve_continuous_are(A, B, Q, R, s=N)``; the law is ``d = -K z``. The gain does not depend on
the road's intensity, so it applies on any road. The closed loop ``A - B K`` driven by white
road velocity gives the stationary r.m.s. values by the Lyapunov equation, with
:func:`models.stationary._output_variances` (the same machinery as the stationary statistic);
with ``force_max`` they are those of the unsaturated law.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import stationary
from .control import ControlError, ControlSpec
from .vehicle import ACTUATOR_GAIN, VehicleModel


@dataclass(frozen=True)
class LQRDesign:
    """One design's LQR: its gain and closed loop.

    Attributes
    ----------
    gain : ndarray (nz,)
        ``K`` of ``d = -K z`` (N per unit of each state).
    state_names : tuple of str
        The states of ``z``, in order.
    a, b_road, b_force, c, d_road, d_force : ndarray
        The open-loop plant (:func:`models.stationary.actuated`), outputs ``outputs``.
    outputs : tuple of str
        Output names.
    """

    gain: np.ndarray
    state_names: tuple[str, ...]
    a: np.ndarray
    b_road: np.ndarray
    b_force: np.ndarray
    c: np.ndarray
    d_road: np.ndarray
    d_force: np.ndarray
    outputs: tuple[str, ...]

    @property
    def closed_loop(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(A - Bd K, B_road, C - Dd K, D_road)`` with the force ``-K z`` as one more output row."""
        k = self.gain
        a = self.a - np.outer(self.b_force, k)
        c = np.vstack([self.c - np.outer(self.d_force, k), -k])
        return a, self.b_road, c, np.append(self.d_road, 0.0)

    def gain_parameters(self) -> dict[str, float]:
        """The gain as the vehicle model's parameters (:data:`models.vehicle.ACTUATOR_GAIN`)."""
        return {f"{ACTUATOR_GAIN}{j}": float(g) for j, g in enumerate(self.gain)}

    def stationary(self, road_class: str, speed: float) -> dict[str, float]:
        """Long-run r.m.s. values of the closed loop on an ISO 8608 road (SI): ``seat_wrms``,
        ``seat_acc_rms``, ``body_acc_rms``, ``seat_defl_rms``, ``susp_defl_rms``,
        ``tire_defl_rms``, ``tire_load_rms`` (inf with tyre damping: white road velocity) and
        ``force_rms`` (N)."""
        a, b, c, d = self.closed_loop
        q = stationary.velocity_intensity(road_class, speed)
        var = stationary._output_variances(a[None], b[None], c[None], q)[0]
        var = np.where(np.abs(d) > 0, np.inf, var)
        rms = dict(zip((*self.outputs, "force"), np.sqrt(np.maximum(var, 0.0))))
        out = {"seat_wrms": rms["seat_wacc"], "seat_acc_rms": rms["seat_acc"],
               "body_acc_rms": rms["body_acc"], "seat_defl_rms": rms["seat_defl"],
               "susp_defl_rms": rms["susp_defl"], "tire_defl_rms": rms["tire_defl"],
               "tire_load_rms": rms["tire_force"], "force_rms": rms["force"]}
        return {k: float(v) for k, v in out.items()}


def weights_of(control: ControlSpec) -> tuple[float, float, float]:
    """``(w_susp, w_tire, w_force)`` of an ``lqr`` spec."""
    p = control.parameters
    return p["w_susp"], p["w_tire"], p["w_force"]


def cost_matrices(model: VehicleModel, params: Mapping[str, Any], weights: tuple[float, float, float]):
    """The plant and ``(Q, R, N)`` of the cost for one design: ``(plant, Q, R, N)`` with ``plant =
    (A, B_road, C, D_road, names, B_force, D_force)`` unbatched."""
    a, b, c, d, names, bd, dd = (m[0] if isinstance(m, np.ndarray) else m
                                 for m in stationary.actuated(model, params))
    w_susp, w_tire, w_force = weights
    load = float(model.static_wheel_load(model.params(params)))
    terms = [("seat_wacc", 1.0), ("susp_defl", w_susp), ("tire_force", w_tire / load ** 2)]
    nz = a.shape[0]
    q = np.zeros((nz, nz))
    n = np.zeros(nz)
    r = w_force
    for name, w in terms:
        i = names.index(name)
        q += w * np.outer(c[i], c[i])
        n += w * c[i] * dd[i]
        r += w * dd[i] ** 2
    return (a, b, c, d, names, bd, dd), q, np.array([[r]]), n[:, None]


def design(model: VehicleModel, params: Mapping[str, Any], control: ControlSpec) -> LQRDesign:
    """The LQR of one design (scalar parameters) for the weights of ``control`` (an ``lqr`` spec).

    Raises
    ------
    models.control.ControlError
        If the Riccati equation has no stabilising solution for these weights and this car
        (``w_force`` so small that the gain is not finite, say): one line, exit status 2.
    """
    from scipy.linalg import solve_continuous_are  # deferred: ~0.25 s to import

    plant, q, r, n = cost_matrices(model, params, weights_of(control))
    a, b, c, d, names, bd, dd = plant
    try:
        with np.errstate(all="ignore"):
            p = solve_continuous_are(a, bd[:, None], q, r, s=n)
            gain = np.linalg.solve(r, bd[None, :] @ p + n.T)[0]
            stable = np.all(np.isfinite(gain)) and np.linalg.eigvals(a - np.outer(bd, gain)).real.max() < 0
    except (np.linalg.LinAlgError, ValueError):
        stable = False
    if not stable:
        raise ControlError(f"control {control}: the LQR's Riccati equation has no stabilising solution for "
                           "these weights and this car (try a larger w_force)")
    return LQRDesign(gain=gain, state_names=state_names(model), a=a, b_road=b, b_force=bd, c=c, d_road=d,
                     d_force=dd, outputs=tuple(names))


def state_names(model: VehicleModel) -> tuple[str, ...]:
    """Names of the LQR's states (``seat_disp-road`` ... ``wk_8``): the order of the gain."""
    from . import weighting

    nf = weighting.statespace("wk")[0].shape[0]
    return (tuple(f"{b}_disp-road" for b in model.bodies) + tuple(f"{b}_vel" for b in model.bodies)
            + tuple(f"wk_{j + 1}" for j in range(nf)))


def gain_parameters(model: VehicleModel, params: Mapping[str, Any],
                    control: ControlSpec) -> tuple[dict, list[LQRDesign]]:
    """The vehicle model's parameters of ``control``'s LQR (one gain per design when ``params``
    holds arrays) and its ``force_max``, and each design's :class:`LQRDesign`."""
    p = model.params(params)
    nd = max([np.size(v) for v in p.values()] + [1])
    designs = [design(model, {k: float(np.broadcast_to(v, (nd,))[i]) for k, v in p.items()}, control)
               for i in range(nd)]
    g = np.array([d.gain for d in designs])
    out: dict[str, Any] = {f"{ACTUATOR_GAIN}{j}": (float(g[0, j]) if nd == 1 else g[:, j])
                           for j in range(g.shape[1])}
    if control.get("force_max") is not None:
        out["force_max"] = float(control.get("force_max"))
    return out, designs
