"""Response metrics of a simulation, in the layout of ``metrics.json``.

Every value is SI; "max" is the maximum absolute value over 0 <= t <= T and
"rms" is ``sqrt(1/T int y^2 dt)``. One value is one-sided: the tyre's
``lift_off_ratio``, ``max f / W`` of the dynamic tyre force ``f = kt (x3 - xr)
+ bt (x3' - xr')``, which acts -f on the wheel, so the road pushes with
``W - f`` and the tyre leaves the road at a ratio of 1.
"""
from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from . import comfort
from .linear import Simulation, Workspace, simulate
from .parameters import NONLINEAR_UNITS
from .road import ISO8608Road
from .scenario import Scenario
from .stationary import stationary_rms
from .vehicle import VehicleModel

#: Signals the metrics need (the simulator computes only these for batches).
METRIC_SIGNALS = ("seat_acc", "seat_disp", "body_acc", "body_disp",
                  "seat_defl", "susp_defl", "tire_defl", "tire_force")

#: Units of the flattened metrics, ``section_field``.
METRIC_UNITS = {
    "seat_acc_max": "m/s^2", "seat_acc_rms": "m/s^2", "seat_disp_max": "m",
    "seat_disp_rms": "m", "seat_wrms": "m/s^2", "seat_vdv": "m/s^1.75",
    "seat_mtvv": "m/s^2", "seat_crest_factor": "-", "seat_comfort": "label",
    "body_acc_max": "m/s^2", "body_acc_rms": "m/s^2", "body_disp_max": "m",
    "body_disp_rms": "m", "body_wrms": "m/s^2",
    "seat_suspension_defl_max": "m", "seat_suspension_defl_rms": "m",
    "suspension_defl_max": "m", "suspension_defl_rms": "m",
    "tire_defl_max": "m", "tire_defl_rms": "m", "tire_load_max": "N",
    "tire_load_rms": "N", "tire_load_ratio_max": "-",
    "tire_lift_off_ratio": "-",
    "stationary_seat_wrms": "m/s^2", "stationary_seat_acc_rms": "m/s^2",
    "stationary_seat_defl_rms": "m", "stationary_susp_defl_rms": "m",
    "stationary_tire_load_rms": "N",
}


#: metrics.json flattened (``section_field``), in its order; ``seat_note`` is left out.
METRIC_COLUMNS = (
    "seat_acc_max", "seat_acc_rms", "seat_disp_max", "seat_disp_rms", "seat_wrms", "seat_vdv",
    "seat_mtvv", "seat_crest_factor", "seat_comfort",
    "body_acc_max", "body_acc_rms", "body_disp_max", "body_disp_rms", "body_wrms",
    "seat_suspension_defl_max", "seat_suspension_defl_rms",
    "suspension_defl_max", "suspension_defl_rms",
    "tire_defl_max", "tire_defl_rms", "tire_load_max", "tire_load_rms", "tire_load_ratio_max",
    "tire_lift_off_ratio", "tire_static_load",
)
STATIONARY_COLUMNS = ("stationary_seat_wrms", "stationary_seat_acc_rms", "stationary_seat_defl_rms",
                      "stationary_susp_defl_rms", "stationary_tire_load_rms")

def actuator_metrics(force: np.ndarray, rel_vel: np.ndarray, dt: float) -> dict[str, float]:
    """Figures of an actuator force ``d`` (N) over 0 <= t <= T, sampled every ``dt`` (s).

    ``rel_vel`` is the suspension's relative velocity ``v = x2' - x3'`` (m/s, extension
    positive). The power the actuator delivers to the car is ``P = -d v`` (W): positive
    when it adds energy (a passive damper has ``P <= 0``). Integrals by the trapezoid
    rule, as every record metric.

    Returns
    -------
    dict
        ``force_rms`` (N), ``force_peak`` (N, max |d|), ``power_mean`` (W, the mean of P),
        ``energy_supplied_J`` (J, the integral of max(P, 0)) and ``energy_net_J`` (J, the
        integral of P).
    """
    d = np.asarray(force, dtype=float)
    p = -d * np.asarray(rel_vel, dtype=float)
    if d.size < 2:  # one sample: no interval to integrate over
        return {"force_rms": float(np.abs(d).max()), "force_peak": float(np.abs(d).max()),
                "power_mean": float(p.mean()), "energy_supplied_J": 0.0, "energy_net_J": 0.0}
    duration = dt * (d.size - 1)
    net = float(comfort._integral(p, dt))  # the trapezoid rule of every record metric
    supplied = float(comfort._integral(np.maximum(p, 0.0), dt))
    return {"force_rms": float(comfort.rms(d, dt)), "force_peak": float(np.abs(d).max()),
            "power_mean": net / duration, "energy_supplied_J": supplied, "energy_net_J": net}


#: Metrics of the nonlinear elements (flattened), each only for a car with the element:
#: bump stops, tyre lift-off, the lower control arm (see :func:`element_columns`).
STOP_COLUMNS = ("stops_hits", "stops_time_s")
LIFT_OFF_COLUMNS = ("tire_lift_offs", "tire_airborne_s")
ARM_COLUMNS = ("arm_angle_max", "arm_angle_rms", "arm_rate_max", "arm_rate_rms", "arm_acc_max", "arm_acc_rms")
METRIC_UNITS.update({"stops_hits": "-", "stops_time_s": "s", "tire_lift_offs": "-", "tire_airborne_s": "s",
                     "arm_angle_max": "rad", "arm_angle_rms": "rad", "arm_rate_max": "rad/s",
                     "arm_rate_rms": "rad/s", "arm_acc_max": "rad/s^2", "arm_acc_rms": "rad/s^2"})


def element_columns(params: Mapping[str, Any]) -> tuple[str, ...]:
    """The nonlinear elements' metric columns of a car with parameters ``params`` (given or
    validated): :data:`STOP_COLUMNS` with a stop gap, :data:`LIFT_OFF_COLUMNS` with
    ``tire_lift_off = 1``, :data:`ARM_COLUMNS` with ``arm_length``; none for a linear car."""
    out: tuple[str, ...] = ()
    if "stop_gap_compression" in params or "stop_gap_rebound" in params:
        out += STOP_COLUMNS
    if np.any(np.asarray(params.get("tire_lift_off", 0.0)) != 0):
        out += LIFT_OFF_COLUMNS
    if "arm_length" in params:
        out += ARM_COLUMNS
    return out


def _mx(y: np.ndarray) -> np.ndarray:
    """``max |y|`` along the last axis: the larger of ``max y`` and ``-min y``, without an ``abs``
    temporary of the whole record (the same values; ``+ 0.0`` turns a -0 of an all -0 record
    into the +0 that ``abs`` gives)."""
    return np.maximum(y.max(axis=-1), -y.min(axis=-1)) + 0.0


def batch_metrics(sim: Simulation) -> dict[str, np.ndarray]:
    """Flattened metrics (``section_field``) of every design, as arrays (N,).

    Does not include the comfort label or the stationary values.
    """
    s, dt = sim.signals, sim.scenario.dt
    aw = s["seat_wacc"]
    out = {
        "seat_acc_max": _mx(s["seat_acc"]), "seat_acc_rms": comfort.rms(s["seat_acc"], dt),
        "seat_disp_max": _mx(s["seat_disp"]), "seat_disp_rms": comfort.rms(s["seat_disp"], dt),
        "seat_wrms": comfort.rms(aw, dt), "seat_vdv": comfort.vdv(aw, dt),
        "seat_mtvv": comfort.mtvv(aw, dt),  # from t = 0: an event at once counts
        "seat_crest_factor": comfort.crest_factor(aw, dt),
        "body_acc_max": _mx(s["body_acc"]), "body_acc_rms": comfort.rms(s["body_acc"], dt),
        "body_disp_max": _mx(s["body_disp"]), "body_disp_rms": comfort.rms(s["body_disp"], dt),
        "body_wrms": comfort.rms(s["body_wacc"], dt),
        "seat_suspension_defl_max": _mx(s["seat_defl"]),
        "seat_suspension_defl_rms": comfort.rms(s["seat_defl"], dt),
        "suspension_defl_max": _mx(s["susp_defl"]),
        "suspension_defl_rms": comfort.rms(s["susp_defl"], dt),
        "tire_defl_max": _mx(s["tire_defl"]), "tire_defl_rms": comfort.rms(s["tire_defl"], dt),
        "tire_load_max": _mx(s["tire_force"]), "tire_load_rms": comfort.rms(s["tire_force"], dt),
    }
    out["tire_load_ratio_max"] = out["tire_load_max"] / sim.static_load
    # one-sided: the unloading side only (+W lifts the tyre off; -W is twice the static load)
    out["tire_lift_off_ratio"] = s["tire_force"].max(axis=-1) / sim.static_load
    counts = getattr(sim, "counts", None) or {}
    if "stops" in counts:
        out["stops_hits"] = np.asarray(counts["stops"]["hits"], float)
        out["stops_time_s"] = np.asarray(counts["stops"]["time_s"], float)
    if "tire" in counts:
        out["tire_lift_offs"] = np.asarray(counts["tire"]["lift_offs"], float)
        out["tire_airborne_s"] = np.asarray(counts["tire"]["airborne_s"], float)
    if "arm_angle" in s:
        for k in ("angle", "rate", "acc"):
            out[f"arm_{k}_max"] = _mx(s[f"arm_{k}"])
            out[f"arm_{k}_rms"] = comfort.rms(s[f"arm_{k}"], dt)
    return out


def stationary_metrics(model: VehicleModel, params: Mapping[str, Any] | None,
                       scenario: Scenario) -> dict[str, np.ndarray] | None:
    """``stationary_*`` metrics for an ISO 8608 road, else None."""
    road = scenario.make_road()
    if not isinstance(road, ISO8608Road):
        return None
    st = stationary_rms(model, params, road.road_class, scenario.speed)
    keys = ("seat_wrms", "seat_acc_rms", "seat_defl_rms", "susp_defl_rms", "tire_load_rms")
    return {f"stationary_{k}": st[k] for k in keys}


def simulation_metrics(sim: Simulation, stationary: bool = True) -> dict[str, np.ndarray]:
    """Flattened metrics (N,) of an existing simulation, plus the ``stationary_*``
    values of its designs on an ISO 8608 road: what :func:`evaluate` gives, without
    simulating again."""
    out = batch_metrics(sim)
    if stationary:
        st = stationary_metrics(sim.model, sim.params, sim.scenario)
        if st:
            out.update(st)
    return out


def evaluate(model: VehicleModel, params: Mapping[str, Any] | None, scenario: Scenario,
             stationary: bool = True, road_samples: np.ndarray | None = None,
             chunk: int = 512, workspace: Workspace | None = None) -> dict[str, np.ndarray]:
    """Flattened metrics of many designs on one scenario, in batches.

    Parameters
    ----------
    model, params, scenario
        As :func:`models.linear.simulate`; array parameters give N designs.
    stationary : bool
        Add the ``stationary_*`` values on ISO 8608 roads.
    road_samples : ndarray, optional
        Precomputed road samples to share.
    chunk : int
        Designs per simulation batch (bounds memory).
    workspace : models.linear.Workspace, optional
        The simulations' output buffers, reused from batch to batch (and, when
        the caller passes the same one, from call to call); by default one for
        this call.

    Returns
    -------
    dict of ndarray (N,)
    """
    if any(k in NONLINEAR_UNITS for k in (params or {})):
        return _evaluate_nonlinear(model, params, scenario, road_samples, chunk)
    p = model.params(params)
    nd = max([np.size(v) for v in p.values()] + [1])
    full = {k: np.broadcast_to(np.asarray(v, float), (nd,)) for k, v in p.items()}
    u = scenario.road_samples() if road_samples is None else road_samples
    parts: list[dict] = []
    ws = Workspace() if workspace is None else workspace  # each batch is done before the next
    for lo in range(0, nd, chunk):
        sub = {k: v[lo:lo + chunk] for k, v in full.items()}
        parts.append(batch_metrics(simulate(model, sub, scenario, METRIC_SIGNALS, u, workspace=ws)))
    out = {k: np.concatenate([pt[k] for pt in parts]) for k in parts[0]}
    if stationary:
        st = stationary_metrics(model, full, scenario)
        if st:
            out.update(st)
    return out


def _evaluate_nonlinear(model, params, scenario, road_samples, chunk) -> dict[str, np.ndarray]:
    """:func:`evaluate` of a car with nonlinear elements (:func:`models.nonlinear.simulate`); it
    has no stationary values."""
    from .nonlinear import simulate as simulate_any

    p = model.car_params(params)
    shared = ("damper_curve", "tire_lift_off")  # what elements the car has: one for every design
    nd = max([np.size(v) for k, v in p.items() if k not in shared] + [1])
    full = {k: (v if k in shared else np.broadcast_to(np.asarray(v, float), (nd,))) for k, v in p.items()}
    u = scenario.road_samples() if road_samples is None else road_samples
    parts = []
    for lo in range(0, nd, chunk):
        sub = {k: (v if k in shared else v[lo:lo + chunk]) for k, v in full.items()}
        parts.append(batch_metrics(simulate_any(model, sub, scenario, METRIC_SIGNALS, u)))
    return {k: np.concatenate([pt[k] for pt in parts]) for k in parts[0]}


def _f(x) -> float | None:
    v = float(x)
    return v if np.isfinite(v) else None


def metrics_document(sim: Simulation, index: int = 0) -> dict:
    """The nested ``metrics.json`` sections for one design of ``sim``.

    Sections ``seat``, ``body``, ``seat_suspension``, ``suspension``,
    ``tire`` and, on ISO 8608 roads for a linear car, ``stationary``; for a car with the
    element, ``stops`` (``hits``, ``time_s``), ``tire``'s ``lift_offs`` and ``airborne_s``,
    and ``arm`` (max and r.m.s. of the angle, rate and acceleration); non-finite values are
    written as null.
    """
    flat = {k: v[index] for k, v in batch_metrics(sim).items()}
    seat = comfort.summary(sim.signals["seat_wacc"][index], sim.scenario.dt)
    doc = {
        "seat": {"acc_max": _f(flat["seat_acc_max"]), "acc_rms": _f(flat["seat_acc_rms"]),
                 "disp_max": _f(flat["seat_disp_max"]), "disp_rms": _f(flat["seat_disp_rms"]),
                 **{k: (_f(v) if isinstance(v, (float, int)) else v) for k, v in seat.items()}},
        "body": {k: _f(flat[f"body_{k}"]) for k in ("acc_max", "acc_rms", "disp_max", "disp_rms", "wrms")},
        "seat_suspension": {k: _f(flat[f"seat_suspension_{k}"]) for k in ("defl_max", "defl_rms")},
        "suspension": {k: _f(flat[f"suspension_{k}"]) for k in ("defl_max", "defl_rms")},
        "tire": {k: _f(flat[f"tire_{k}"]) for k in
                 ("defl_max", "defl_rms", "load_max", "load_rms", "load_ratio_max", "lift_off_ratio")},
    }
    doc["tire"]["static_load"] = float(sim.static_load[index])
    if "stops_hits" in flat:  # the nonlinear elements' counts and the arm, only where fitted
        doc["stops"] = {"hits": int(flat["stops_hits"]), "time_s": _f(flat["stops_time_s"])}
    if "tire_lift_offs" in flat:
        doc["tire"]["lift_offs"] = int(flat["tire_lift_offs"])
        doc["tire"]["airborne_s"] = _f(flat["tire_airborne_s"])
    if "arm_angle_max" in flat:
        doc["arm"] = {k: _f(flat[f"arm_{k}"]) for k in
                      ("angle_max", "angle_rms", "rate_max", "rate_rms", "acc_max", "acc_rms")}
    control = getattr(sim, "control", None)
    if control is not None and not control.passive:  # the law's own section; no passive statistic
        doc["control"] = control_document(sim, index)
        return doc
    if any(k in NONLINEAR_UNITS for k in sim.params):
        return doc  # no stationary (Gaussian, linear) response of a nonlinear car
    params = {k: float(np.broadcast_to(v, (sim.n_designs,))[index]) for k, v in sim.params.items()}
    st = stationary_metrics(sim.model, params, sim.scenario)
    if st:
        doc["stationary"] = {k.removeprefix("stationary_"): _f(v[0]) for k, v in st.items()}
    return doc


#: Relative tolerance at which a force counts as at its limit (``saturation_fraction``).
SATURATION_RTOL = 1e-9


def control_document(sim: Simulation, index: int = 0) -> dict:
    """The ``control`` section of ``metrics.json`` for design ``index`` of a controlled car.

    ``force`` is the actuator force d (N) of an active law, or the controlled damper's force
    ``c v`` of a semi-active one; ``P = -force v`` (W) is the power delivered to the car (``v =
    v2 - v3``); ``power_mean`` its mean, ``energy_supplied_J`` the integral of ``max(P, 0)``,
    ``energy_net_J`` of ``P`` over ``0 <= t <= T`` (trapezoidal rule on the samples).
    ``saturation_fraction``: the fraction of samples at the force limit (``lqr`` with
    ``force_max``; 0 without) or with the damping at ``c_min`` or ``c_max`` (semi-active: the
    desired force is out of reach). An ``lqr`` law adds ``gain`` (N per unit of each named
    state) and ``stationary``, its closed loop's r.m.s. values on an ISO 8608 road from the
    Lyapunov equation (``unsaturated``: true when ``force_max`` is set, which they ignore).
    """
    control = sim.control
    s = {k: v[index] for k, v in sim.signals.items()}
    v = s["body_vel"] - s["wheel_vel"]
    force = s["actuator_force"] if control.active else s["damper_force"]
    dt = sim.scenario.dt
    if control.active:
        fmax = control.get("force_max")
        sat = 0.0 if fmax is None else float(np.mean(np.abs(force) >= fmax * (1 - SATURATION_RTOL)))
    else:
        lo, hi = control.get("c_min"), control.get("c_max")
        c = s["damper_c"]
        sat = float(np.mean((c <= lo * (1 + SATURATION_RTOL)) | (c >= hi * (1 - SATURATION_RTOL))))
    doc: dict[str, Any] = {
        "spec": str(control), "law": control.law, "parameters": control.parameters,
        **{k: _f(x) for k, x in actuator_metrics(force, v, dt).items()},  # the bound's figures too
        "saturation_fraction": sat,
    }
    if control.active and sim.lqr:
        design = sim.lqr[index]
        doc["gain"] = {n: float(g) for n, g in zip(design.state_names, design.gain)}
        road = sim.scenario.make_road()
        if isinstance(road, ISO8608Road) and not any(k in NONLINEAR_UNITS for k in sim.params):
            st = design.stationary(road.road_class, sim.scenario.speed)
            doc["stationary"] = {**{k: _f(x) for k, x in st.items()},
                                 "unsaturated": control.get("force_max") is not None}
    return doc


#: Metrics (flattened names) that may be undefined without anything being wrong:
#: the MTVV of a record shorter than its 1 s window, the crest factor of a zero
#: record, and (see :func:`may_be_undefined`) every stationary value: there is no
#: stationary state without damping, and the tyre-load r.m.s. is infinite with
#: tyre damping.
MAY_BE_UNDEFINED = ("seat_mtvv", "seat_crest_factor", "seat_note", "seat_comfort")


def may_be_undefined(name: str) -> bool:
    """Whether the flattened metric ``name`` may be NaN/null in a valid result."""
    return name in MAY_BE_UNDEFINED or name.startswith("stationary_")


def non_finite(doc: Mapping[str, Any]) -> list[str]:
    """Names (``section.field``) of the metrics of a ``metrics.json``-like
    document that are NaN, infinite or null although they must be defined.

    A result with any of them must not be written or labelled: the simulation
    overflowed (e.g. ``kt = 1e300``) or the input was not representable.
    """
    bad = []
    for section, fields in doc.items():
        items = fields.items() if isinstance(fields, Mapping) else [(None, fields)]
        for k, v in items:
            name = section if k is None else f"{section}.{k}"
            if may_be_undefined(name.replace(".", "_")):
                continue
            if v is None or (isinstance(v, (float, np.floating)) and not np.isfinite(v)):
                bad.append(name)
    return bad


def flatten(doc: Mapping[str, Any]) -> dict[str, Any]:
    """``metrics.json`` sections flattened to ``section_field`` keys."""
    out: dict[str, Any] = {}
    for section, fields in doc.items():
        if isinstance(fields, Mapping):
            for k, v in fields.items():
                out[f"{section}_{k}"] = v
    return out


def metric_rows(flat: dict[str, np.ndarray], static_load) -> list[dict[str, Any]]:
    """One row per design from flattened metric arrays (N,), with the comfort label
    and the static wheel load (N, scalar or per design) added. A design whose
    time-domain metrics are not finite (an overflow) gets no label and an
    ``error`` naming the first such metric."""
    n = len(flat["seat_wrms"])
    static = np.broadcast_to(np.asarray(static_load, float), (n,))
    rows = []
    for i in range(n):
        row = {k: float(v[i]) for k, v in flat.items()}
        row["seat_comfort"] = comfort.comfort_label(row["seat_wrms"])
        row["tire_static_load"] = float(static[i])
        bad = [k for k, v in row.items()
               if isinstance(v, float) and not np.isfinite(v) and not may_be_undefined(k)]
        if bad:
            row["error"] = f"metric {bad[0]} is not finite (the response overflowed)"
        rows.append(row)
    return rows
