"""Quarter-car vehicle models, each defined once.

A model is its parameters plus one function of the equations of motion,
written with plain arithmetic so that it evaluates on floats, on NumPy
arrays (one entry per design) and on CasADi symbols alike. The numeric
state-space matrices (:meth:`VehicleModel.matrices`) and the CasADi
right-hand side used by the optimizer both come from that one function.

Paper erratum
-------------
Equation (3) of the source paper reads
``mu x3'' - k2(x2-x3) - b2(x2'-x3') - kt(x3-xr) = 0``. With ``- kt`` the tyre
pushes the wheel away from the road and the model is unstable. The physical
equation, implemented here, is
``mu x3'' - k2(x2-x3) - b2(x2'-x3') + kt(x3-xr) + bt(x3'-xr') = 0``.

States are displacements from static equilibrium, so gravity does not appear;
the static wheel load is ``(mp + ms + mu) g``.
"""
from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import weighting
from .parameters import G0, NONLINEAR_UNITS, UNITS, validate, validate_nonlinear

Params = Mapping[str, Any]

#: Output signals every model provides (SI units), in file column order.
OUTPUTS: tuple[str, ...] = (
    "seat_disp", "seat_vel", "seat_acc",
    "body_disp", "body_vel", "body_acc",
    "wheel_disp", "wheel_vel", "wheel_acc",
    "seat_defl", "susp_defl", "tire_defl", "tire_force",
)

OUTPUT_UNITS: dict[str, str] = {
    "seat_disp": "m", "seat_vel": "m/s", "seat_acc": "m/s^2",
    "body_disp": "m", "body_vel": "m/s", "body_acc": "m/s^2",
    "wheel_disp": "m", "wheel_vel": "m/s", "wheel_acc": "m/s^2",
    "seat_defl": "m", "susp_defl": "m", "tire_defl": "m", "tire_force": "N",
}


#: Output signals of the nonlinear elements (only when one is set; see :func:`element_forces`),
#: and of the lower control arm (only when ``arm_length`` is set; see :func:`arm_kinematics`).
NONLINEAR_OUTPUTS: tuple[str, ...] = ("damper_force", "spring_force", "stop_force", "tire_contact")
ARM_OUTPUTS: tuple[str, ...] = ("arm_angle", "arm_rate", "arm_acc")

NONLINEAR_OUTPUT_UNITS: dict[str, str] = {
    "damper_force": "N", "spring_force": "N", "stop_force": "N", "tire_contact": "-",
    "arm_angle": "rad", "arm_rate": "rad/s", "arm_acc": "rad/s^2",
}


# ---- nonlinear elements: each force law written once ------------------------------------
#
# Every element is piecewise linear. Its force law is plain arithmetic on the state and on
# *indicators* ``on[name]``, one per switch: the Heaviside step of the switch's value
# (:func:`element_switches`, affine in the state and the road). The exact stepper
# (models/nonlinear.py) passes 0/1 numbers, one linear region per pattern, and locates the
# instants where a switch's value crosses 0; a CasADi transcription passes a smoothed step of
# the same switch values. Conventions: ``d = x2 - x3`` and ``x1 - x2`` extension positive, a
# suspension force acts -f on the body and +f on the wheel, ``f_tire`` acts -f on the wheel and
# the road pushes on the wheel with ``W - f_tire`` (W the static wheel load).

def _curve(p: Params):
    """Breakpoints, forces and segment slopes of the damper table, or None."""
    table = p.get("damper_curve")
    if table is None:
        return None
    vs, fs = table
    slopes = [(fs[j + 1] - fs[j]) / (vs[j + 1] - vs[j]) for j in range(len(vs) - 1)]
    return vs, fs, slopes


def _desired(p: Params, body_vel, wheel_vel):
    """The semi-active damper's desired force ``c_sky v2 - c_ground v3`` (N)."""
    return p["c_sky"] * body_vel - p["c_ground"] * wheel_vel


def element_switches(p: Params, seat_rate, d, rate, tire_defl, tire_rate, load,
                     body_vel=None, wheel_vel=None) -> dict:
    """Value of every switch the parameters ``p`` set: the element changes law where it crosses 0.

    ``seat_rate`` is the seat deflection velocity ``x1' - x2'`` (None for a car without a
    seat), ``d``/``rate`` the suspension deflection and its velocity, ``tire_defl``/``tire_rate``
    ``x3 - xr`` and ``x3' - xr'``, ``load`` the static wheel load W (N), ``body_vel``/``wheel_vel``
    ``v2`` and ``v3`` (the semi-active damper's desired force needs them).

    The semi-active damper (``c_min`` in ``p``, see :mod:`models.control`) switches where the
    rate ``v`` changes sign and where its desired force ``F*`` crosses ``c_min v`` or ``c_max v``.
    """
    s = {}
    if seat_rate is not None and "b1_rebound" in p:
        s["seat_rebound"] = seat_rate
    curve = _curve(p)
    if "b2_rebound" in p or curve is not None or "c_min" in p:
        s["rebound"] = rate
    if "c_min" in p:
        want = _desired(p, body_vel, wheel_vel)
        s["semi_low"] = want - p["c_min"] * rate
        s["semi_high"] = want - p["c_max"] * rate
    if curve is not None:
        for j in range(1, len(curve[0]) - 1):
            s[f"curve_{j}"] = rate - curve[0][j]
    if "stop_gap_rebound" in p:
        s["stop_rebound"] = d - p["stop_gap_rebound"]
    if "stop_gap_compression" in p:
        s["stop_compression"] = -(d + p["stop_gap_compression"])
    if p.get("tire_lift_off", 0):
        s["lift_off"] = p["kt"] * tire_defl + p["bt"] * tire_rate - load
    return s


def seat_force(p: Params, s, rate, on):
    """Seat force ``k1 (x1 - x2)`` plus its damper: ``b1`` in compression, ``b1_rebound`` in rebound."""
    f = p["k1"] * s + p["b1"] * rate
    if "b1_rebound" in p:
        f = f + (p["b1_rebound"] - p["b1"]) * rate * on["seat_rebound"]
    return f


def element_forces(p: Params, d, rate, tire_defl, tire_rate, load, on, body_vel=None, wheel_vel=None) -> dict:
    """Forces of the suspension and the tyre, with the nonlinear elements ``p`` sets.

    Returns ``spring`` ``k2 d``; ``damper``: ``b2 v`` in compression and ``b2_rebound v`` in
    rebound, or the measured table (linear between points, extrapolated beyond, minus
    ``curve_offset``, times ``curve_rebound_scale``/``curve_compression_scale``); ``stop``:
    ``stop_k (d - stop_gap_rebound)`` beyond the rebound gap and ``stop_k (d +
    stop_gap_compression)`` beyond the compression gap; ``susp`` their sum; ``tire``:
    ``kt (x3 - xr) + bt (x3' - xr')``, capped at W with ``tire_lift_off``; ``contact`` 1 on the
    road, 0 airborne.

    With a semi-active damper (``c_min`` in ``p``) ``damper`` is the median of the desired force
    ``F* = c_sky v2 - c_ground v3``, ``c_min v`` and ``c_max v``: the nearest force ``c v`` with
    ``c`` in ``[c_min, c_max]`` (it replaces ``b2 v``; continuous in the state).
    """
    spring = p["k2"] * d
    curve = _curve(p)
    if "c_min" in p:
        want = _desired(p, body_vel, wheel_vel)
        lo, hi, pos = on["semi_low"], on["semi_high"], on["rebound"]
        soft, hard = p["c_min"] * rate, p["c_max"] * rate  # hard > soft in extension (v > 0)
        damper = (want * (lo + hi - 2.0 * lo * hi)  # between the two: the desired force
                  + lo * hi * (pos * hard + (1.0 - pos) * soft)  # above both: the larger
                  + (1.0 - lo) * (1.0 - hi) * (pos * soft + (1.0 - pos) * hard))  # below both
    elif curve is None:
        damper = p["b2"] * rate
        if "b2_rebound" in p:
            damper = damper + (p["b2_rebound"] - p["b2"]) * rate * on["rebound"]
    else:
        vs, fs, m = curve
        base = fs[0] - p.get("curve_offset", 0.0) + m[0] * (rate - vs[0])
        for j in range(1, len(vs) - 1):
            base = base + (m[j] - m[j - 1]) * (rate - vs[j]) * on[f"curve_{j}"]
        comp = p.get("curve_compression_scale", 1.0)
        damper = (comp + (p.get("curve_rebound_scale", 1.0) - comp) * on["rebound"]) * base
    stop = 0.0 * d
    if "stop_gap_rebound" in p:
        stop = stop + p["stop_k"] * (d - p["stop_gap_rebound"]) * on["stop_rebound"]
    if "stop_gap_compression" in p:
        stop = stop + p["stop_k"] * (d + p["stop_gap_compression"]) * on["stop_compression"]
    tire = p["kt"] * tire_defl + p["bt"] * tire_rate
    contact = 1.0 + 0.0 * d
    if p.get("tire_lift_off", 0):
        tire = tire - (tire - load) * on["lift_off"]
        contact = 1.0 - on["lift_off"] + 0.0 * d
    return {"spring": spring, "damper": damper, "stop": stop, "susp": spring + damper + stop,
            "tire": tire, "contact": contact}


def arm_kinematics(length, d, rate, acc) -> dict:
    """Lower control arm of ``length`` (m): ``theta = asin(d / length)`` from the static position
    (positive in rebound), its rate and its acceleration, from the suspension deflection ``d``, its
    velocity and its acceleration."""
    c2 = length ** 2 - d ** 2
    root = c2 ** 0.5
    return {"arm_angle": np.arcsin(d / length), "arm_rate": rate / root,
            "arm_acc": acc / root + rate ** 2 * d / (c2 * root)}


# ---- a state-feedback actuator (models/lqr.py designs its gain) ----------------------------
#
# The gain is the parameters ``lqr_k0``, ``lqr_k1``, ... (one value per design each), on the
# state ``z = [positions - xr, velocities, Wk filter states]`` (the LQR's road-relative state);
# ``force_max`` saturates the force. Written once, as the other elements: the saturation is two
# switches, so the exact stepper steps a saturated controller exactly too.

#: Prefix of the feedback gain's parameters (``lqr_k0`` ... one per state of :func:`feedback_state`).
ACTUATOR_GAIN = "lqr_k"


def feedback_state(q, v, xf, xr) -> list:
    """The state the gain multiplies: positions relative to the road, velocities, filter states."""
    return [qi - xr for qi in q] + list(v) + list(xf)


def _unsaturated(p: Params, q, v, xf, xr):
    z = feedback_state(q, v, xf, xr)
    u = 0.0 * z[0]
    for j, zj in enumerate(z):
        u = u - p[f"{ACTUATOR_GAIN}{j}"] * zj
    return u


def actuator_switches(p: Params, q, v, xf, xr) -> dict:
    """The saturation's switches (``force_max`` in ``p``): ``u - force_max`` and ``-u - force_max``."""
    if "force_max" not in p:
        return {}
    u = _unsaturated(p, q, v, xf, xr)
    return {"force_high": u - p["force_max"], "force_low": -u - p["force_max"]}


def actuator_force(p: Params, q, v, xf, xr, on=None):
    """The actuator force ``d = -K z`` (N), held within ``+-force_max`` when ``p`` sets it."""
    u = _unsaturated(p, q, v, xf, xr)
    if "force_max" not in p:
        return u
    return u - (u - p["force_max"]) * on["force_high"] - (u + p["force_max"]) * on["force_low"]


def _filter_rates(xf, acc) -> list:
    """Derivatives of the Wk filter's states (models.weighting.statespace) driven by ``acc``."""
    af, bf, _, _ = weighting.statespace("wk")
    out = []
    for i in range(af.shape[0]):
        r = bf[i] * acc
        for j in range(af.shape[1]):
            if af[i, j] != 0.0:
                r = r + af[i, j] * xf[j]
        out.append(r)
    return out


def _nonlinear_outputs(forces: dict) -> dict:
    return {"damper_force": forces["damper"], "spring_force": forces["spring"],
            "stop_force": forces["stop"], "tire_contact": forces["contact"]}


def _seat3_load(p: Params):
    return (p["mp"] + p["ms"] + p["mu"]) * G0


def _seat3_switches(p: Params, q, v, xr, vr) -> dict:
    return element_switches(p, v[0] - v[1], q[1] - q[2], v[1] - v[2], q[2] - xr, v[2] - vr, _seat3_load(p),
                            v[1], v[2])


def _seat3_accelerations(p: Params, q, v, xr, vr, on=None, force=None):
    x1, x2, x3 = q
    v1, v2, v3 = v
    if on is not None:  # the nonlinear elements' region ``on`` (see element_forces)
        f_seat = seat_force(p, x1 - x2, v1 - v2, on)
        f = element_forces(p, x2 - x3, v2 - v3, x3 - xr, v3 - vr, _seat3_load(p), on, v2, v3)
        f_susp, f_tire = f["susp"], f["tire"]
        if force is not None:  # the actuator acts as f_susp does
            f_susp = f_susp + force
        return [-f_seat / p["mp"], (f_seat - f_susp) / p["ms"], (f_susp - f_tire) / p["mu"]]
    f_seat = p["k1"] * (x1 - x2) + p["b1"] * (v1 - v2)
    f_susp = p["k2"] * (x2 - x3) + p["b2"] * (v2 - v3)
    if force is not None:
        f_susp = f_susp + force
    # The physical sign (paper's eq. 3 has -kt): the tyre pulls the wheel to the road.
    f_tire = p["kt"] * (x3 - xr) + p["bt"] * (v3 - vr)
    return [-f_seat / p["mp"], (f_seat - f_susp) / p["ms"], (f_susp - f_tire) / p["mu"]]


def _seat3_outputs(p: Params, q, v, a, xr, vr, on=None) -> dict:
    out = {
        "seat_disp": q[0], "seat_vel": v[0], "seat_acc": a[0],
        "body_disp": q[1], "body_vel": v[1], "body_acc": a[1],
        "wheel_disp": q[2], "wheel_vel": v[2], "wheel_acc": a[2],
        "seat_defl": q[0] - q[1], "susp_defl": q[1] - q[2], "tire_defl": q[2] - xr,
        "tire_force": p["kt"] * (q[2] - xr) + p["bt"] * (v[2] - vr),
    }
    if on is not None:
        f = element_forces(p, q[1] - q[2], v[1] - v[2], q[2] - xr, v[2] - vr, _seat3_load(p), on, v[1], v[2])
        out["tire_force"] = f["tire"]
        out.update(_nonlinear_outputs(f))
    return out


def _qc2_load(p: Params):
    return (p["ms"] + p["mu"]) * G0


def _qc2_switches(p: Params, q, v, xr, vr) -> dict:
    return element_switches(p, None, q[0] - q[1], v[0] - v[1], q[1] - xr, v[1] - vr, _qc2_load(p), v[0], v[1])


def _qc2_accelerations(p: Params, q, v, xr, vr, on=None, force=None):
    x2, x3 = q
    v2, v3 = v
    if on is not None:
        f = element_forces(p, x2 - x3, v2 - v3, x3 - xr, v3 - vr, _qc2_load(p), on, v2, v3)
        f_susp = f["susp"] if force is None else f["susp"] + force
        return [-f_susp / p["ms"], (f_susp - f["tire"]) / p["mu"]]
    f_susp = p["k2"] * (x2 - x3) + p["b2"] * (v2 - v3)
    if force is not None:
        f_susp = f_susp + force
    f_tire = p["kt"] * (x3 - xr) + p["bt"] * (v3 - vr)
    return [-f_susp / p["ms"], (f_susp - f_tire) / p["mu"]]


def _qc2_outputs(p: Params, q, v, a, xr, vr, on=None) -> dict:
    # No seat: the occupant rides rigidly on the body, so seat signals are the body's.
    out = {
        "seat_disp": q[0], "seat_vel": v[0], "seat_acc": a[0],
        "body_disp": q[0], "body_vel": v[0], "body_acc": a[0],
        "wheel_disp": q[1], "wheel_vel": v[1], "wheel_acc": a[1],
        "seat_defl": 0.0 * q[0], "susp_defl": q[0] - q[1], "tire_defl": q[1] - xr,
        "tire_force": p["kt"] * (q[1] - xr) + p["bt"] * (v[1] - vr),
    }
    if on is not None:
        f = element_forces(p, q[0] - q[1], v[0] - v[1], q[1] - xr, v[1] - vr, _qc2_load(p), on, v[0], v[1])
        out["tire_force"] = f["tire"]
        out.update(_nonlinear_outputs(f))
    return out


@dataclass(frozen=True)
class StateSpace:
    """Linear model ``x' = A x + B0 xr + B1 xr'``, ``y = C x + D0 xr + D1 xr'``.

    Arrays carry a leading design axis: ``A`` is (N, n, n), ``B0`` (N, n),
    ``C`` (N, ny, n), ``D0`` (N, ny). ``x = [positions, velocities]``.
    """

    A: np.ndarray
    B0: np.ndarray
    B1: np.ndarray
    C: np.ndarray
    D0: np.ndarray
    D1: np.ndarray
    outputs: tuple[str, ...]
    B2: np.ndarray | None = None  # the actuator force's column (N) when asked for (``force=True``)
    D2: np.ndarray | None = None

    def row(self, name: str) -> int:
        """Index of output ``name`` in ``C``."""
        return self.outputs.index(name)


@dataclass(frozen=True)
class VehicleModel:
    """A quarter-car model: parameters and one definition of its equations.

    Attributes
    ----------
    name : str
        The model's name (a key of :data:`MODELS`).
    bodies : tuple of str
        The masses whose vertical displacements are the degrees of freedom.
    parameters : tuple of str
        Parameter names (SI units, see :data:`models.parameters.UNITS`).
    nominal : dict
        The paper's nominal values.
    tunable : tuple of str
        The parameters a design optimisation may tune (the default design
        variables), in order; their units are :attr:`tunable_units`.
    masses : tuple of str
        The mass parameters the tyre carries: their sum times g is the
        static wheel load.
    constraints : tuple of str
        The output signals (:data:`OUTPUTS`) that design limits apply to.
        A limit on any other signal is meaningless for this model (the
        2-DOF car has no seat, so its ``seat_defl`` is identically 0).
    """

    name: str
    title: str
    bodies: tuple[str, ...]
    parameters: tuple[str, ...]
    nominal: dict[str, float]
    accelerations: Callable = field(repr=False)
    output_map: Callable = field(repr=False)
    tunable: tuple[str, ...] = ()
    masses: tuple[str, ...] = ()
    constraints: tuple[str, ...] = ()
    switches: Callable | None = field(default=None, repr=False)
    seat_elements: bool = False

    def __post_init__(self) -> None:
        # a declaration that names a parameter the model does not have is a bug
        for what in ("tunable", "masses"):
            bad = [n for n in getattr(self, what) if n not in self.parameters]
            if bad:
                raise ValueError(f"model {self.name}: {what} names unknown parameters {bad}")
        bad = [s for s in self.constraints if s not in OUTPUTS]
        if bad:
            raise ValueError(f"model {self.name}: constraints name unknown signals {bad}")

    @property
    def tunable_units(self) -> dict[str, str]:
        """Unit of every tunable parameter (SI, from :data:`models.parameters.UNITS`)."""
        return {n: UNITS[n] for n in self.tunable}

    @property
    def ndof(self) -> int:
        """Number of degrees of freedom."""
        return len(self.bodies)

    @property
    def nstates(self) -> int:
        """Number of states (positions then velocities)."""
        return 2 * self.ndof

    def params(self, overrides: Params | None = None) -> dict[str, Any]:
        """Nominal parameters updated with ``overrides``, validated.

        Raises
        ------
        models.parameters.ParameterError
            On an unknown name or a value out of range.
        """
        merged = dict(self.nominal)
        merged.update(overrides or {})
        return validate(merged, self.parameters)

    def car_params(self, overrides: Params | None = None) -> dict[str, Any]:
        """Nominal parameters updated with ``overrides``, which may also hold the nonlinear
        elements' parameters (:data:`models.parameters.NONLINEAR_UNITS`), validated: the
        model's parameters by :meth:`params`, the elements' by
        :func:`models.parameters.validate_nonlinear` (only those given are in the result).

        Raises
        ------
        models.parameters.ParameterError
            On an unknown name or a value out of range, naming the parameter.
        """
        over = dict(overrides or {})
        nl = {k: over.pop(k) for k in list(over) if k in NONLINEAR_UNITS}
        return {**self.params(over), **validate_nonlinear(nl, seat=self.seat_elements)}

    def total_mass(self, p: Params):
        """Mass carried by the tyre (kg)."""
        return sum(p[m] for m in self.masses)

    def static_wheel_load(self, p: Params):
        """Static tyre load (N): total mass times g."""
        return self.total_mass(p) * G0

    def state_count(self, p: Params) -> int:
        """States of the car with ``p``: :attr:`nstates`, plus the Wk filter's 8 with a
        state-feedback actuator (:func:`actuator_force`), whose gain reads them."""
        return self.nstates + (weighting.statespace("wk")[0].shape[0] if ACTUATOR_GAIN + "0" in p else 0)

    def _split(self, x) -> tuple[list, list, list]:
        n = self.ndof
        return list(x[:n]), list(x[n:2 * n]), list(x[2 * n:])

    def rhs(self, p: Params, x, xr, vr, on=None, force=None) -> list:
        """State derivative ``[velocities, accelerations]`` for any numeric type.

        ``x`` is a sequence of states; works with CasADi symbols. ``on`` (nonlinear cars only)
        maps each switch of :meth:`switch_values` to its indicator (see :func:`element_forces`).
        ``force`` is an actuator force d (N) between body and wheel, as an input; a car whose
        ``p`` holds a feedback gain (:func:`actuator_force`) computes its own from the state,
        whose last 8 entries are then its Wk filter's (their derivatives follow).
        """
        q, v, xf = self._split(x)
        if ACTUATOR_GAIN + "0" not in p:
            if on is None and force is None:
                return v + list(self.accelerations(p, q, v, xr, vr))
            return v + list(self.accelerations(p, q, v, xr, vr, on, force))
        d = actuator_force(p, q, v, xf, xr, on)
        a = self.accelerations(p, q, v, xr, vr, on, d)
        acc = self.output_map(p, q, v, a, xr, vr)["seat_acc"]  # the filter's input, occupant's acceleration
        return v + list(a) + _filter_rates(xf, acc)

    def signals(self, p: Params, x, xr, vr, on=None, force=None) -> dict:
        """All :data:`OUTPUTS` as expressions of the state and the road (with ``on``, also
        :data:`NONLINEAR_OUTPUTS`; with a feedback gain in ``p`` or a ``force``, also
        ``actuator_force``, N)."""
        q, v, xf = self._split(x)
        if ACTUATOR_GAIN + "0" in p:
            force = actuator_force(p, q, v, xf, xr, on)
        if on is None and force is None:
            a = self.accelerations(p, q, v, xr, vr)
            return self.output_map(p, q, v, a, xr, vr)
        a = self.accelerations(p, q, v, xr, vr, on, force)
        out = self.output_map(p, q, v, a, xr, vr) if on is None else self.output_map(p, q, v, a, xr, vr, on)
        if force is not None:
            out["actuator_force"] = force
        return out

    def switch_values(self, p: Params, x, xr, vr) -> dict:
        """Value of every switch of the nonlinear elements ``p`` sets (see :func:`element_switches`)
        and of a saturated actuator (:func:`actuator_switches`)."""
        q, v, xf = self._split(x)
        s = self.switches(p, q, v, xr, vr)
        if ACTUATOR_GAIN + "0" in p:
            s.update(actuator_switches(p, q, v, xf, xr))
        return s

    def matrices(self, p: Params, outputs: tuple[str, ...] = OUTPUTS, force: bool = False) -> StateSpace:
        """Numeric state-space matrices for one or many parameter sets.

        The equations are linear, so each column is the equations evaluated
        on a unit vector; nothing is written twice. ``force``: also the columns ``B2``/``D2`` of
        an actuator force d (N) between body and wheel (``-d`` on the body, ``+d`` on the wheel).
        """
        pv = self.params(p)
        nd = max([np.size(val) for val in pv.values()] + [1])
        pv = {k: np.broadcast_to(np.asarray(val, float), (nd,)) for k, val in pv.items()}
        n = self.nstates
        zero = np.zeros(nd)

        def evaluate(x, xr, vr, d=None):
            dx = self.rhs(pv, x, xr, vr, force=d)
            y = self.signals(pv, x, xr, vr, force=d)
            return (np.stack([zero + d for d in dx], -1),
                    np.stack([zero + y[o] for o in outputs], -1))

        cols_a, cols_c = [], []
        for j in range(n):
            e = [zero + (1.0 if i == j else 0.0) for i in range(n)]
            dx, y = evaluate(e, zero, zero)
            cols_a.append(dx)
            cols_c.append(y)
        x0 = [zero] * n
        b0, d0 = evaluate(x0, zero + 1.0, zero)
        b1, d1 = evaluate(x0, zero, zero + 1.0)
        b2 = d2 = None
        if force:
            b2, d2 = evaluate(x0, zero, zero, zero + 1.0)
        return StateSpace(np.stack(cols_a, -1), b0, b1, np.stack(cols_c, -1), d0, d1, outputs, b2, d2)

    def state_space(self, params: Params | None = None):
        """One design as a :class:`scipy.signal.StateSpace` (continuous time, SI).

        States ``x = [positions, velocities]`` of :attr:`bodies` (m, m/s) from
        static equilibrium; inputs road height ``xr`` (m) and, when ``bt > 0``,
        road velocity ``xr'`` (m/s); outputs every :data:`OUTPUTS` signal in
        :data:`OUTPUT_UNITS`. The names are attached as ``input_names``,
        ``output_names`` and ``state_names``.

        scipy.signal is imported here, not at module import: the simulator and
        the CLI do not need it (start-up time).
        """
        from scipy import signal

        p = self.params(params)
        if any(np.ndim(v) for v in p.values()):
            raise ValueError("state_space takes one design: scalar parameters only")
        ss = self.matrices(p)
        with_vel = bool(p["bt"] > 0)
        b = np.column_stack([ss.B0[0], ss.B1[0]]) if with_vel else ss.B0[0][:, None]
        d = np.column_stack([ss.D0[0], ss.D1[0]]) if with_vel else ss.D0[0][:, None]
        sys = signal.StateSpace(ss.A[0], b, ss.C[0], d)
        sys.input_names = ("road_height", "road_velocity")[:2 if with_vel else 1]
        sys.output_names = OUTPUTS
        sys.state_names = tuple(f"{b}_disp" for b in self.bodies) + tuple(f"{b}_vel" for b in self.bodies)
        return sys

    def control_state_space(self, params: Params | None = None):
        """The same design as a python-control ``StateSpace`` with named signals.

        Needs the optional extra ``control`` (``pip install "qcar[control]"``).
        """
        try:
            import control
        except ImportError:
            raise ImportError("python-control is not installed: pip install 'qcar[control]'") from None
        s = self.state_space(params)
        return control.ss(s.A, s.B, s.C, s.D, inputs=list(s.input_names), outputs=list(s.output_names),
                          states=list(s.state_names), name=self.name)


SEAT3 = VehicleModel(
    name="seat3",
    title="3-DOF quarter car with passenger seat",
    bodies=("seat", "body", "wheel"),
    parameters=("mp", "ms", "mu", "b1", "b2", "k1", "k2", "kt", "bt"),
    nominal={"mp": 78.0, "ms": 325.0, "mu": 45.0, "b1": 850.0, "b2": 1550.0,
             "k1": 8550.0, "k2": 24000.0, "kt": 190000.0, "bt": 0.0},
    accelerations=_seat3_accelerations,
    output_map=_seat3_outputs,
    tunable=("b1", "b2", "k1", "k2"),
    masses=("mp", "ms", "mu"),
    constraints=("susp_defl", "seat_defl", "tire_force"),
    switches=_seat3_switches,
    seat_elements=True,
)

QC2 = VehicleModel(
    name="qc2",
    title="2-DOF quarter car (no seat)",
    bodies=("body", "wheel"),
    parameters=("ms", "mu", "b2", "k2", "kt", "bt"),
    nominal={"ms": 325.0, "mu": 45.0, "b2": 1550.0, "k2": 24000.0,
             "kt": 190000.0, "bt": 0.0},
    accelerations=_qc2_accelerations,
    output_map=_qc2_outputs,
    tunable=("b2", "k2"),
    masses=("ms", "mu"),
    constraints=("susp_defl", "tire_force"),
    switches=_qc2_switches,
)

MODELS: dict[str, VehicleModel] = {m.name: m for m in (SEAT3, QC2)}

#: The model used when none is named: the paper's car.
DEFAULT_MODEL = SEAT3.name

#: Every tunable parameter of any model, in declaration order (the parameter
#: columns of files that hold designs of any model, such as ``pareto.csv``).
ALL_TUNABLE: tuple[str, ...] = tuple(dict.fromkeys(n for m in MODELS.values() for n in m.tunable))


def model_help() -> str:
    """``name: title`` of every model, for help texts (the default first)."""
    return "; ".join(f"{m.name}: {m.title}" + (" (default)" if m.name == DEFAULT_MODEL else "")
                     for m in MODELS.values())


def get_model(name: str) -> VehicleModel:
    """Look a model up by name (``seat3`` or ``qc2``).

    Raises
    ------
    ValueError
        For an unknown name.
    """
    try:
        return MODELS[name]
    except KeyError:
        raise ValueError(f"unknown model '{name}' (known: {', '.join(MODELS)})") from None
