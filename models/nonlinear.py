"""One simulator for all cars: the exact stepper, and an event-located exact stepper for the
piecewise-linear elements (dual-rate dampers, damper tables, bump stops, tyre lift-off).

:func:`simulate` hands a linear car to :func:`models.linear.simulate` unchanged (today's
exact stepper, the same results to the bit). A car with a nonlinear element is stepped here.

Method. Every element is piecewise linear (``models/vehicle.py``, :func:`element_forces`):
between the instants where a switch's value (:func:`element_switches`, affine in the state and
the road) crosses 0, the car is the affine system ``x' = A_r x + B0_r xr + B1_r xr' + c_r`` of
its region r (the pattern of switch indicators). Over one sample interval the road is linear
(first-order hold), so with the augmented state ``z = [x, xr, xr', 1]`` each region is
``z' = M_r z`` and a full step is ``z(h) = expm(M_r h) z(0)``, exact. Each design's regions are
built from the model's equations when first visited, and cached: ``M_r``, the Taylor stack
``T_j = (M_r h)^j / j!`` summed to 1e-17 (its sum is the step; scaling and squaring when the
series is slow) and the lockstep rows.

- **Lockstep.** All designs advance together, one sample at a time, each with the rows of its
  current region. One product gives the state and every switch's value and change over a step
  at both ends, so a design whose switch changes sign (or turns back within one step's travel
  of 0) is flagged, and only the flagged designs are stepped again, one by one.
- **Events.** A flagged step is redone in the Taylor form of the exact solution,
  ``z(s w) = sum_j (s w / h)^j T_j z0`` over the remaining width w (halved if the series is
  slow): the switch values are polynomials of s, sampled at 8 points to find the first sign
  change, whose root is then found by Newton's method inside its bracket, to ~1e-16 of the step.
  The state is advanced to the event, the switch flips, the new region's series is taken, and the
  step goes on; up to 64 events per step. The car's right-hand side is continuous across every
  switch (each force law is continuous), so a crossing is transversal and sliding cannot occur;
  a switch that only touches 0 changes nothing (a touch shorter than 1/8 of a step may go unseen).
- **Compiled.** With numba, ``models/_nlkernel.py`` runs the same loop in machine code (see
  :data:`USE_KERNEL`); the regions are still built here.
- **Signals.** The states at the samples are exact; the outputs are the model's
  :meth:`VehicleModel.signals` evaluated on them with the indicators of the sample, so that
  accelerations and forces follow the same equations (the road velocity of the outputs is the
  sampled road's gradient, as the linear stepper's).
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import control as control_laws
from . import weighting
from .errors import ParameterError
from .linear import Simulation
from .linear import simulate as _linear_simulate
from .parameters import NONLINEAR_UNITS
from .scenario import Scenario
from .vehicle import NONLINEAR_OUTPUTS, OUTPUTS, VehicleModel, arm_kinematics

#: Names of the nonlinear elements' parameters (see :data:`models.parameters.NONLINEAR_UNITS`).
NONLINEAR_PARAMETERS: tuple[str, ...] = tuple(NONLINEAR_UNITS)
#: Parameters every design of a batch shares (what elements exist): never stacked per design.
SHARED_PARAMETERS: tuple[str, ...] = ("damper_curve", "tire_lift_off")

#: The compiled kernel (needs numba): True, False, or None for automatic: when numba is already
#: loaded, or the work (designs x samples) is at least :data:`KERNEL_MIN_WORK`; importing numba
#: and loading the compiled kernel costs ~0.5 s once per process, 10 times one NumPy-stepped design.
USE_KERNEL: bool | None = None
KERNEL_MIN_WORK = 50_000
MAX_KERNEL_SWITCHES = 62  # the kernel codes a region as the bits of one int64
PREBUILD_REGIONS = 16  # at most this many regions per design: all built at once, vectorised
GRID = 8  # points per (remaining) step at which a flagged step's switch polynomials are sampled
MAX_TERMS = 40  # Taylor terms before the width is halved
MAX_EVENTS = 64  # events within one sample interval before it is finished without further switching
#: A stiff region (its series at one step does not converge) is stepped in sub-widths, halved
#: until the series converges; at most this many halvings of one step (2**12 sub-widths a step,
#: a region rate x dt of ~4e4), beyond which its fastest mode is unresolvable at this dt. A
#: plausible car's regions are near 10 (the nominal car's at the default dt: 9.6).
MAX_HALVINGS = 12
_S = (np.arange(1, GRID + 1) / GRID)[:, None] ** np.arange(MAX_TERMS + 1)  # grid powers


@dataclass
class NonlinearSimulation(Simulation):
    """A :class:`models.linear.Simulation` with the nonlinear elements' counts.

    ``counts`` holds, per design (arrays (N,)), over 0 <= t <= duration:
    ``stops``: ``hits`` (times a stop engages, either side) and ``time_s`` (time engaged);
    ``tire``: ``lift_offs`` (times the tyre leaves the road) and ``airborne_s``. Also
    ``events``: every switching event located, lead-in included (all designs).
    """

    counts: dict = field(default_factory=dict)
    control: control_laws.ControlSpec = control_laws.PASSIVE
    lqr: list = field(default_factory=list)  # each design's models.lqr.LQRDesign (lqr laws)


def rows_of(sim: Simulation, lo: int, hi: int) -> Simulation:
    """Designs ``lo:hi`` of a batched simulation (views, no copy), its counts included."""
    from dataclasses import replace

    params = {k: (v[lo:hi] if np.ndim(v) and not _shared(k, v) else v) for k, v in sim.params.items()}
    out = replace(sim, signals={k: v[lo:hi] for k, v in sim.signals.items()}, params=params,
                  static_load=None if sim.static_load is None else sim.static_load[lo:hi])
    if isinstance(sim, NonlinearSimulation):
        out.counts = {g: ({k: v[lo:hi] for k, v in c.items()} if isinstance(c, dict) else c)
                      for g, c in sim.counts.items()}
    return out


def split_params(model: VehicleModel, params: Mapping[str, Any] | None,
                 control: control_laws.ControlSpec | None = None) -> tuple[dict, dict]:
    """``(linear, nonlinear)``: the model's parameters validated (nominal values filled in) and
    the nonlinear elements' parameters validated (only those given), with a semi-active
    ``control``'s gains (:func:`models.control.element_parameters`; ``params`` may override them).

    Raises
    ------
    models.parameters.ParameterError
        On an unknown name or a bad value, naming the parameter.
    """
    params = dict(params or {})
    gains = {k: params.pop(k) for k in list(params) if k in control_laws.SEMI_ACTIVE_PARAMETERS}
    p = model.car_params(params)
    nl = {k: v for k, v in p.items() if k in NONLINEAR_UNITS}
    nl.update(control_laws.element_parameters(control or control_laws.PASSIVE, gains, nl))
    return {k: v for k, v in p.items() if k not in NONLINEAR_UNITS}, nl


def is_nonlinear(params: Mapping[str, Any] | None) -> bool:
    """Whether ``params`` names any nonlinear element's parameter."""
    return any(k in NONLINEAR_UNITS for k in (params or {}))


def arm_reach(sim: Simulation, index: int = 0) -> tuple[float, float] | None:
    """``(peak |x2 - x3| m, arm_length m)`` of design ``index`` when the suspension travel
    reached or passed the lower control arm's reach (``asin(d / arm_length)`` undefined, so no
    ``arm_angle``), else None (also for a car without an arm)."""
    if "arm_length" not in sim.params or "arm_angle" not in sim.signals:
        return None
    length = float(np.broadcast_to(sim.params["arm_length"], (sim.n_designs,))[index])
    peak = float(np.abs(sim.signals["susp_defl"][index]).max())
    if peak < length and np.all(np.isfinite(sim.signals["arm_angle"][index])):
        return None
    return peak, length


def compression_rates(model: VehicleModel, params: Mapping[str, Any]) -> dict[str, Any]:
    """The model's own parameters of the car linearised about its static state with the
    compression rates: ``b2`` (and ``b1``) as given, a dual-rate damper's compression value;
    with a damper table, ``b2`` is the table's slope just below 0 m/s times
    ``curve_compression_scale``. Stops and lift-off are idle at the static state (the gaps are
    free travel), so they drop out. ``params`` are validated car parameters (scalars)."""
    out = {k: v for k, v in params.items() if k in model.parameters}
    table = params.get("damper_curve")
    if table is not None:
        vs, fs = (np.asarray(a, float) for a in table)
        j = int(np.clip(np.searchsorted(vs, 0.0) - 1, 0, vs.size - 2))
        slope = (fs[j + 1] - fs[j]) / (vs[j + 1] - vs[j])
        out["b2"] = float(slope) * float(params.get("curve_compression_scale", 1.0))
    return out


def simulate(model: VehicleModel, params: Mapping[str, Any] | None = None,
             scenario: Scenario | None = None, outputs: tuple[str, ...] = OUTPUTS,
             road_samples: np.ndarray | None = None,
             control: control_laws.ControlSpec | str | None = None) -> Simulation:
    """Simulate one or many designs, linear or not, passive or controlled.

    Same arguments as :func:`models.linear.simulate`; ``params`` may also hold the nonlinear
    elements' parameters (:data:`NONLINEAR_PARAMETERS`) and a semi-active law's gains
    (``c_sky``, ``c_ground``, ``c_min``, ``c_max``, one value per design), ``control`` a control
    law (:mod:`models.control`; default passive). A passive linear car is
    :func:`models.linear.simulate` itself. Any other returns a :class:`NonlinearSimulation` whose
    signals add :data:`models.vehicle.NONLINEAR_OUTPUTS` (and :data:`models.vehicle.ARM_OUTPUTS`
    with ``arm_length``; ``damper_c``, the damping ``c(t)`` (N s/m), with a semi-active law) to
    ``outputs``.
    """
    control = control_laws.check_simulable(control_laws.parse(control or "passive"))
    if control.passive and not is_nonlinear(params):
        return _linear_simulate(model, params, scenario, outputs, road_samples)
    lin, nl = split_params(model, params, control)
    designs: list = []
    if control.active:
        from .lqr import gain_parameters

        gains, designs = gain_parameters(model, lin, control)
        nl.update(gains)
    if nl.get("tire_lift_off") == 0.0:
        del nl["tire_lift_off"]  # the default: no element
    if not nl and control.passive:
        return _linear_simulate(model, lin, scenario, outputs, road_samples)
    scenario = scenario or Scenario()
    u = scenario.road_samples() if road_samples is None else np.asarray(road_samples, float)
    z0, v0 = scenario.start_road()
    sim = _simulate(model, {**lin, **nl}, scenario, u, z0, v0, outputs)
    sim.control, sim.lqr = control, designs
    return sim


class _Regions:
    """The affine matrices of each design's regions, built when first visited and cached."""

    def __init__(self, model: VehicleModel, p: dict, nd: int, names: tuple[str, ...], h: float):
        self.model, self.names, self.h, self.nd = model, names, h, nd
        # one parameter set per design (scalars), for the per-design region matrices
        self.per = [{k: (v if _shared(k, v) else v[i]) for k, v in p.items()} for i in range(nd)]
        self.n2 = model.state_count(self.per[0])  # with an actuator's filter states
        self.m = self.n2 + 3
        self.W = np.stack([self._switch_matrix(self.per[i]) for i in range(nd)])  # (N, ns, m)
        self.cache: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}

    def _columns(self, fn) -> np.ndarray:
        """Columns of an affine function of ``(x, xr, xr', 1)``: unit vectors minus the constant."""
        n2 = self.n2
        zero = [0.0] * n2
        c = np.asarray(fn(zero, 0.0, 0.0), float)
        cols = []
        for j in range(n2):
            e = [1.0 if i == j else 0.0 for i in range(n2)]
            cols.append(np.asarray(fn(e, 0.0, 0.0), float) - c)
        cols.append(np.asarray(fn(zero, 1.0, 0.0), float) - c)
        cols.append(np.asarray(fn(zero, 0.0, 1.0), float) - c)
        cols.append(c)
        return np.stack(cols, -1)

    def _switch_matrix(self, p: dict) -> np.ndarray:
        def fn(x, xr, vr):
            s = self.model.switch_values(p, x, xr, vr)
            return [0.0 + s[k] for k in self.names]
        return self._columns(fn)

    def augmented(self, i: int, bits: tuple) -> np.ndarray:
        """``M_r`` (m, m) of design i in the region ``bits`` (one bool per switch)."""
        on = {k: float(b) for k, b in zip(self.names, bits)}
        p = self.per[i]
        m = np.zeros((self.m, self.m))
        m[:self.n2] = self._columns(lambda x, xr, vr: [0.0 + d for d in self.model.rhs(p, x, xr, vr, on)])
        m[self.n2, self.n2 + 1] = 1.0  # xr' = slope; the slope and the 1 are constant
        return m

    def prebuild(self, p: dict) -> None:
        """Build every region of every design at once, vectorised over designs, when there are at
        most :data:`PREBUILD_REGIONS` (a dual-rate car has 4); the rest are built on first use."""
        ns, nd, n2, m, h = len(self.names), self.nd, self.n2, self.m, self.h
        if 2 ** ns > PREBUILD_REGIONS:
            return
        # the equations evaluated once per region on every column at once: unit states, then
        # xr = 1, xr' = 1 and the origin (the constant), along a last axis of m columns;
        # elementwise, so each column is the same arithmetic as one evaluation per column
        pc = {k: (v if _shared(k, v) else np.asarray(v)[:, None]) for k, v in p.items()}
        eye = np.eye(m)
        xs = [eye[i] for i in range(n2)]
        for code in range(2 ** ns):
            bits = tuple(bool(code >> j & 1) for j in range(ns))
            on = {k: float(b) for k, b in zip(self.names, bits)}
            dx = np.stack([np.broadcast_to(np.asarray(d, float), (nd, m))
                           for d in self.model.rhs(pc, xs, eye[n2], eye[n2 + 1], on)], axis=1)
            a = np.zeros((nd, m, m))
            a[:, :n2, :m - 1] = dx[:, :, :m - 1] - dx[:, :, m - 1:]
            a[:, :n2, m - 1] = dx[:, :, m - 1]
            a[:, n2, n2 + 1] = 1.0
            mh = a * h
            terms = [np.broadcast_to(np.eye(m), (nd, m, m))]
            for j in range(1, MAX_TERMS + 1):
                terms.append(terms[-1] @ mh / j)
                if np.abs(terms[-1]).max() < 1e-17:
                    break
            else:
                continue  # a stiff region: built per design on first use
            t = np.stack(terms, axis=1)  # (N, J+1, m, m)
            phi = t[:, ::-1].sum(axis=1)
            w = self.W
            wm = w @ a
            rows = np.concatenate([phi[:, :n2], w @ phi, w, h * (wm @ phi), h * wm], axis=1)
            for i in range(nd):
                self.cache[(i, bits)] = _Region.made(a[i], phi[i], rows[i], t[i])

    def get(self, i: int, bits: tuple) -> _Region:
        """Design i's region ``bits`` (one bool per switch), built on first use."""
        key = (i, bits)
        hit = self.cache.get(key)
        if hit is None:
            m = self.augmented(i, bits)
            _check_resolvable(m, self.h)
            hit = self.cache[key] = _Region(m, self.W[i], self.h, self.n2)
        return hit


class _Region:
    """One region of one design: ``M``, the exact step ``phi = expm(M h)``, the lockstep rows
    ``P = [Phi_x; W Phi; W; h W M Phi; h W M]`` (the state, the switch values at both ends and
    their changes over one step at both ends) and the Taylor stack ``T[j] = (M h)^j / j!`` of
    partial steps (None if it converges too slowly: then the width is halved)."""

    __slots__ = ("M", "phi", "P", "T", "J")

    def __init__(self, m: np.ndarray, w: np.ndarray, h: float, n2: int):
        self.M = m
        mh = m * h
        terms = [np.eye(m.shape[0])]
        for j in range(1, MAX_TERMS + 1):
            terms.append(terms[-1] @ mh / j)
            if np.abs(terms[-1]).max() < 1e-17:
                break
        else:
            terms = None
        self.T = None if terms is None else np.array(terms)
        self.J = 0 if terms is None else len(terms) - 1
        # the full step: the converged series itself (smallest terms first), else scaling and squaring
        self.phi = _expm(mh) if terms is None else self.T[::-1].sum(axis=0)
        wm = w @ m
        self.P = np.vstack([self.phi[:n2], w @ self.phi, w, h * (wm @ self.phi), h * wm])


    @classmethod
    def made(cls, m: np.ndarray, phi: np.ndarray, rows: np.ndarray, t: np.ndarray) -> _Region:
        """A region from its parts, built elsewhere (:meth:`_Regions.prebuild`)."""
        r = cls.__new__(cls)
        r.M, r.phi, r.P, r.T, r.J = m, phi, rows, t, t.shape[0] - 1
        return r


def _expm(a: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring of the Taylor series, for a region whose series
    converges slowly (scipy's Pade expm costs ~100 times more on these small matrices)."""
    norm = np.abs(a).sum(axis=1).max()
    sq = max(0, int(np.ceil(np.log2(norm / 0.25)))) if norm > 0.25 else 0
    b = a / 2.0 ** sq
    term = np.eye(a.shape[0])
    out = term.copy()
    for j in range(1, 40):
        term = term @ b / j
        out += term
        if np.abs(term).max() < 1e-18 * np.abs(out).max():
            break
    for _ in range(sq):
        out = out @ out
    return out


def _shared(name: str, value) -> bool:
    """A value all designs share: the damper table and the lift-off switch (what elements exist)."""
    return name in SHARED_PARAMETERS


def _taylor(m: np.ndarray, z: np.ndarray, width: float, h: float) -> tuple[np.ndarray, float]:
    """``(K, w)``: ``z(s w) = sum_j K[j] s^j`` for 0 <= s <= 1, the exact solution of
    ``z' = m z`` from ``z``, with ``w <= width`` (halved until the series converges, never below
    ``h / 2**MAX_HALVINGS`` of the step ``h``: :func:`_check_resolvable` otherwise)."""
    scale = np.abs(z).max()
    floor = h / 2.0 ** MAX_HALVINGS
    while True:
        terms = [z]
        k = z
        for j in range(1, MAX_TERMS + 1):
            k = m @ k * (width / j)
            terms.append(k)
            if np.abs(k).max() <= 1e-18 * scale and j >= 3:
                return np.array(terms), width
        if not np.isfinite(k).all() or width / 2 < floor:
            _check_resolvable(m, h, force=True)
        width /= 2


def _check_resolvable(m: np.ndarray, h: float, force: bool = False) -> None:
    """Refuse a region whose fastest mode the stepper cannot resolve at the step ``h`` (s):
    non-finite equations, or a rate x dt (the row-sum norm of ``m h``) beyond what
    :data:`MAX_HALVINGS` halvings of a step resolve; ``force``: the series already failed.

    Raises
    ------
    ParameterError
        Naming the fastest mode (Hz) and the step: parameters such as a near-zero mass.
    """
    norm = float(np.abs(m).sum(axis=1).max()) * h if np.isfinite(m).all() else np.inf
    if not force and norm <= 2.0 ** MAX_HALVINGS * 10.0:
        return
    if not np.isfinite(norm):
        raise ParameterError("the nonlinear car's equations are not finite for these parameters "
                             "(a near-zero or overflowing mass, stiffness or damping?); check --set values")
    rate = float(np.abs(np.linalg.eigvals(m)).max())
    raise ParameterError(f"the nonlinear car's fastest mode ({rate / (2 * np.pi):.3g} Hz, rate x dt "
                         f"{rate * h:.3g}) cannot be resolved at dt = {h:.3g} s; check the --set "
                         "values (a near-zero mass?) or use a smaller --dt")


def _horner(c, s: float) -> float:
    out = 0.0
    for a in reversed(c):
        out = out * s + a
    return out


def _root(c: list, a: float, b: float) -> float:
    """Root of the polynomial ``c`` (ascending coefficients) in [a, b], where it changes sign:
    Newton's method from the secant, kept inside the shrinking bracket (bisection otherwise)."""
    fa, fb = _horner(c, a), _horner(c, b)
    if fa == 0:
        return a
    dc = [j * c[j] for j in range(1, len(c))]
    x = a - fa * (b - a) / (fb - fa)
    for _ in range(100):
        fx = _horner(c, x)
        if fx == 0:
            return x
        if (fx > 0) == (fa > 0):
            a, fa = x, fx
        else:
            b = x
        d = _horner(dc, x)
        xn = x - fx / d if d != 0 else 0.5 * (a + b)
        if not a <= xn <= b:
            xn = 0.5 * (a + b)
        if abs(xn - x) <= 1e-16 or b - a <= 1e-16:
            return xn
        x = xn
    return x


class _Stepper:
    """The event-located exact stepper over one road, all designs in lockstep."""

    def __init__(self, regions: _Regions, h: float, track: list[int]):
        self.r, self.h, self.track = regions, h, track
        self.flips: list[tuple[int, int, float, bool]] = []  # (design, switch, time, on), tracked switches
        self.events = 0
        self.powers = np.arange(MAX_TERMS + 1)

    def event_step(self, i: int, z: np.ndarray, bits: np.ndarray, t0: float) -> np.ndarray:
        """Redo design i's step from ``z`` in region ``bits`` (changed in place), locating events."""
        reg, h = self.r, self.h
        tau, nev = 0.0, 0
        while h - tau > 1e-15 * h:
            region = reg.get(i, tuple(bits))
            if region.T is None:  # a stiff region: the series of the remaining width, halved as needed
                k, width = _taylor(region.M, z, h - tau, h)
                c = k @ reg.W[i].T
            else:
                width = h - tau
                pw = (width / h) ** self.powers[:region.J + 1]
                tz = region.T @ z  # (J+1, m): z(s width) = sum_j pw[j] tz[j] s^j
                c = (tz @ reg.W[i].T) * pw[:, None]  # (J+1, ns): the switch values' polynomials in s
            sgn = np.where(bits, 1.0, -1.0)
            g = (_S[:, :c.shape[0]] @ c) * sgn  # signed margins at the grid
            bad = g < 0
            if nev >= MAX_EVENTS or not bad.any():
                if region.T is None:
                    z = k.sum(axis=0)
                elif tau == 0.0:
                    z = region.phi @ z
                else:
                    z = pw @ tz
                tau += width
                continue
            row = int(np.argmax(bad.any(axis=1)))
            sa, sb = (row / GRID), (row + 1) / GRID
            roots = {}
            for j in np.flatnonzero(bad[row]):
                cj = c[:, j].tolist()
                if _horner(cj, sa) * sgn[j] < 0:  # already on the wrong side: switch at sa
                    roots[j] = sa
                else:
                    roots[j] = _root(cj, sa, sb)
            s = min(roots.values())
            if region.T is None:
                z = np.power(s, np.arange(k.shape[0])) @ k
            else:
                z = (s * width / h) ** self.powers[:region.J + 1] @ tz
            tau += s * width
            for j, sj in roots.items():
                if sj <= s + 1e-14:
                    bits[j] = not bits[j]
                    nev += 1
                    self.events += 1
                    if j in self.track:
                        self.flips.append((i, j, t0 + tau, bool(bits[j])))
        return z


def lead_in_state(model: VehicleModel, params: Mapping[str, Any], scenario: Scenario
                  ) -> tuple[np.ndarray, np.ndarray]:
    """The exact state at t = 0 of N designs, and their seat acceleration over the lead-in.

    What the collocation NLP of a nonlinear car needs of the lead-in (its state at t = 0 and
    what drives the Wk filter there), stepped as :func:`simulate` steps it, lead-in only.

    Returns
    -------
    (x0, seat_acc)
        ``x0`` (N, nstates): positions then velocities (m, m/s) at t = 0; ``seat_acc``
        (N, lead_steps + 1): the seat acceleration (m/s^2) at every lead-in sample, t = 0 included.
    """
    lin, nl = split_params(model, params)
    if nl.get("tire_lift_off") == 0.0:
        del nl["tire_lift_off"]  # the default: no element
    p = {**lin, **nl}
    lead = scenario.lead_steps
    u = scenario.road_samples()[:lead + 1]
    z0, v0 = scenario.start_road()
    if not nl:  # a linear car: the same stepping with no switch (one region)
        from .linear import propagate

        ss = model.matrices(lin, ("seat_acc",) + tuple(f"{b}_disp" for b in model.bodies)
                            + tuple(f"{b}_vel" for b in model.bodies))
        x0 = np.zeros((ss.A.shape[0], model.nstates))
        x0[:, :model.ndof] = z0
        x0[:, model.ndof:] = v0
        y = propagate(ss, u, scenario.dt, x0)
        return y[:, 1:, -1], y[:, 0]
    hist, regions, names, _, p = _step(model, p, scenario, u, z0, v0)
    x = np.ascontiguousarray(hist.transpose(1, 2, 0))  # (N, n2, T)
    vr = np.gradient(u, scenario.dt) if u.size > 1 else np.zeros_like(u)
    w = regions.W
    n2 = hist.shape[2]
    gs = np.matmul(w[:, :, :n2], x) + (w[:, :, n2, None] * u + w[:, :, n2 + 1, None] * vr
                                       + w[:, :, n2 + 2, None])
    on = {k: (gs[:, j] > 0).astype(float) for j, k in enumerate(names)}
    pb = {k: (v if _shared(k, v) else v[:, None]) for k, v in p.items()}
    acc = model.signals(pb, [x[:, j] for j in range(n2)], u, vr, on)["seat_acc"]
    return x[:, :model.nstates, -1], np.broadcast_to(np.asarray(acc, float), (x.shape[0], u.size)).copy()


def _simulate(model: VehicleModel, p: dict, scenario: Scenario, u: np.ndarray, z0: float, v0: float,
              outputs: tuple[str, ...]) -> NonlinearSimulation:
    hist, regions, names, stepper, p = _step(model, p, scenario, u, z0, v0)
    return _finish(model, p, scenario, u, hist, regions, names, stepper, outputs)


def _step(model: VehicleModel, p: dict, scenario: Scenario, u: np.ndarray, z0: float, v0: float):
    """Step the designs ``p`` over the road samples ``u``: ``(hist, regions, names, stepper, p)``,
    ``hist`` (T, N, nstates) the exact states at the samples."""
    h = scenario.dt
    nd = max([np.size(v) for k, v in p.items() if not _shared(k, v)] + [1])
    p = {k: (v if _shared(k, v) else np.broadcast_to(np.asarray(v, float), (nd,)).copy())
         for k, v in p.items()}
    p0 = {k: (v if _shared(k, v) else v[0]) for k, v in p.items()}
    n, n2 = model.ndof, model.state_count(p0)
    probe = model.switch_values(p0, [0.0] * n2, 0.0, 0.0)
    names = tuple(probe)
    ns = len(names)
    regions = _Regions(model, p, nd, names, h)
    regions.prebuild(p)
    track = [j for j, k in enumerate(names) if k.startswith("stop_") or k == "lift_off"]
    stepper = _Stepper(regions, h, track)
    lead = scenario.lead_steps
    t0 = -lead * h

    nt = u.size
    road = np.empty((max(nt - 1, 1), 2))
    road[:, 0] = u[:road.shape[0]]
    road[:, 1] = np.diff(u) / h if nt > 1 else 0.0
    zin = np.zeros((nd, n2 + 3))
    zin[:, :n] = z0  # every mass at the road height, moving with the road (a filter at rest)
    zin[:, n:2 * n] = v0
    zin[:, n2 + 2] = 1.0
    hist = np.empty((nt, nd, n2))
    hist[0] = zin[:, :n2]
    # the region at the start: each switch's sign (0 counts as off)
    zin[:, n2:n2 + 2] = road[0]
    bits = np.einsum("nsm,nm->ns", regions.W, zin) > 0
    pcur = np.stack([regions.get(i, tuple(bits[i])).P for i in range(nd)])
    if _want_kernel(nd * nt) and ns <= MAX_KERNEL_SWITCHES and _kernel() is not None:
        if _run_kernel(regions, bits, hist, road, h, stepper, t0, ns, n2):
            return hist, regions, names, stepper, p
        stepper.flips.clear()
        stepper.events = 0
    sgn = np.where(bits, 1.0, -1.0)
    sgn2 = np.concatenate([sgn, sgn], axis=1)
    out = np.empty((nd, n2 + 4 * ns, 1))
    o = out[:, :, 0]
    og, od = o[:, n2:n2 + 2 * ns], o[:, n2 + 2 * ns:]  # rows: [x(h) | g(h) | g(0) | h g'(h) | h g'(0)]
    ox = o[:, :n2]
    for k in range(nt - 1):
        zin[:, n2:n2 + 2] = road[k]
        np.matmul(pcur, zin[:, :, None], out=out)
        g = og * sgn2  # signed margins at both ends
        if (g < np.abs(od)).any():
            for i in np.flatnonzero(_flagged(g, od, sgn, ns)):
                b = bits[i].copy()
                z = stepper.event_step(i, zin[i].copy(), b, t0 + k * h)
                ox[i] = z[:n2]
                if (b != bits[i]).any():
                    bits[i] = b
                    pcur[i] = regions.get(i, tuple(b)).P
                    sgn[i] = np.where(b, 1.0, -1.0)
                    sgn2[i] = np.concatenate([sgn[i], sgn[i]])
        zin[:, :n2] = ox
        hist[k + 1] = ox
    return hist, regions, names, stepper, p


def _want_kernel(work: int) -> bool:
    """Whether to step with the compiled kernel (see :data:`USE_KERNEL`)."""
    if USE_KERNEL is not None:
        return USE_KERNEL
    import sys

    return "numba" in sys.modules or work >= KERNEL_MIN_WORK


def _kernel():
    """The compiled kernel's entry (models/_nlkernel.py), or None without numba; imported on first
    use, so that a linear car never loads numba."""
    from . import _nlkernel

    return _nlkernel.run


def _run_kernel(regions: _Regions, bits: np.ndarray, hist: np.ndarray, road: np.ndarray, h: float,
                stepper: _Stepper, t0: float, ns: int, n2: int, flip_cap: int = 4096) -> bool:
    """The same stepping by the compiled kernel (models/_nlkernel.py); fills ``hist`` and the
    stepper's flips and event count. False if a region is too stiff for it (the caller then
    steps with NumPy)."""
    nd = hist.shape[1]
    m = n2 + 3
    cap = 4 * nd
    P = np.zeros((cap, n2 + 4 * ns, m))
    T = np.zeros((cap, MAX_TERMS + 1, m, m))
    J = np.zeros(cap, np.int64)
    rcode = np.full((nd, 4), -1, np.int64)  # design i's regions: codes and indices into P, T, J
    rindex = np.zeros((nd, 4), np.int64)
    rcount = np.zeros(nd, np.int64)
    count = 0
    weights = 1 << np.arange(ns)

    def add(i: int, code: int) -> None:
        nonlocal P, T, J, count, cap, rcode, rindex
        if count == cap:
            cap *= 2
            P = np.concatenate([P, np.zeros_like(P)])
            T = np.concatenate([T, np.zeros_like(T)])
            J = np.concatenate([J, np.zeros_like(J)])
        if rcount[i] == rcode.shape[1]:
            rcode = np.concatenate([rcode, np.full_like(rcode, -1)], axis=1)
            rindex = np.concatenate([rindex, np.zeros_like(rindex)], axis=1)
        region = regions.get(i, tuple(bool(code >> j & 1) for j in range(ns)))
        P[count] = region.P
        if region.T is None:
            J[count] = -1
        else:
            J[count] = region.J
            T[count, :region.J + 1] = region.T
        rcode[i, rcount[i]] = code
        rindex[i, rcount[i]] = count
        rcount[i] += 1
        count += 1

    code0 = (bits * weights).sum(axis=1).astype(np.int64)
    for i in range(nd):
        add(i, int(code0[i]))
    k0 = np.zeros(nd, np.int64)
    flips = np.zeros((flip_cap, 4))
    nfl = np.zeros(1, np.int64)
    counters = np.zeros(1, np.int64)
    track = np.zeros(ns, np.int64)
    track[stepper.track] = 1
    while True:
        status, i, code = _kernel()(P, T, J, regions.W, rcode, rindex, rcount, hist, road, h, k0, code0,
                                    flips, nfl, counters, track, ns, n2, GRID, MAX_EVENTS)
        if status == 0:
            break
        if status == 2:
            return False
        add(int(i), int(code))
    if nfl[0] == flip_cap:  # more tracked events than room: again with more
        return _run_kernel(regions, bits, hist, road, h, stepper, t0, ns, n2, 4 * flip_cap)
    stepper.events = int(counters[0])
    stepper.flips.extend((int(f[0]), int(f[1]), float(f[2]) + t0, bool(f[3])) for f in flips[:nfl[0]])
    return True


def _flagged(g: np.ndarray, d: np.ndarray, sgn: np.ndarray, ns: int) -> np.ndarray:
    """Designs whose step must be redone with events: a switch changed sign across the step (or
    its region disagrees with its sign at the start), or turned back within the step near 0.
    ``g`` holds the signed margins at the end and the start, ``d`` the changes over one step."""
    crossed = (g < 0).any(axis=1)
    g1, g0 = g[:, :ns], g[:, ns:]
    d1, d0 = d[:, :ns] * sgn, d[:, ns:] * sgn
    # moving towards 0 at the start and away at the end, with a margin the step could cover
    turned = (d0 < 0) & (d1 > 0) & (np.minimum(g0, g1) < np.maximum(-d0, d1))
    return crossed | turned.any(axis=1)


def _finish(model, p, scenario, u, hist, regions, names, stepper, outputs) -> NonlinearSimulation:
    h, lead = scenario.dt, scenario.lead_steps
    nd = hist.shape[1]
    n2 = hist.shape[2]
    nt = u.size
    x = np.ascontiguousarray(hist.transpose(1, 2, 0))  # (N, n2, T)
    vr = np.gradient(u, h)  # as the linear stepper's road-velocity feedthrough
    w = regions.W
    gs = np.matmul(w[:, :, :n2], x) + (w[:, :, n2, None] * u + w[:, :, n2 + 1, None] * vr
                                       + w[:, :, n2 + 2, None])  # (N, ns, T)
    on = {k: (gs[:, j] > 0).astype(float) for j, k in enumerate(names)}
    pb = {k: (v if _shared(k, v) else v[:, None]) for k, v in p.items()}
    sig_all = model.signals(pb, [x[:, j] for j in range(n2)], u, vr, on)

    def full(a):
        a = np.asarray(a, float)
        return a if a.shape == (nd, nt) else np.broadcast_to(a, (nd, nt)).copy()

    want = tuple(dict.fromkeys(outputs + NONLINEAR_OUTPUTS + (("actuator_force",) if "actuator_force"
                                                               in sig_all else ())))
    sig = {name: full(sig_all[name])[:, lead:] for name in want}
    if "c_min" in p:  # the semi-active damping c = F / v (c_min where v = 0: no force either way)
        rate = sig["body_vel"] - sig["wheel_vel"] if "body_vel" in sig else (
            full(sig_all["body_vel"])[:, lead:] - full(sig_all["wheel_vel"])[:, lead:])
        lo, hi = (np.broadcast_to(np.asarray(p[k], float), (nd,))[:, None] for k in ("c_min", "c_max"))
        with np.errstate(divide="ignore", invalid="ignore"):
            c = np.where(rate != 0, sig["damper_force"] / np.where(rate != 0, rate, 1.0), lo)
        sig["damper_c"] = np.clip(c, lo, hi)
    if "arm_length" in p:
        d = sig_all["susp_defl"]
        length = p["arm_length"] if np.ndim(p["arm_length"]) == 0 else p["arm_length"][:, None]
        with np.errstate(invalid="ignore", divide="ignore"):  # beyond the arm's reach: NaN (see arm_reach)
            arm = arm_kinematics(length, d, sig_all["body_vel"] - sig_all["wheel_vel"],
                                 sig_all["body_acc"] - sig_all["wheel_acc"])
        sig.update({k: full(v)[:, lead:] for k, v in arm.items()})
    hist_s = lead * h
    sig["seat_wacc"] = weighting.apply(sig_all["seat_acc"], h, "wk", hist_s)[:, lead:]
    if "body_acc" in outputs:
        sig["body_wacc"] = weighting.apply(sig_all["body_acc"], h, "wk", hist_s)[:, lead:]
    counts = _counts(names, stepper, gs[:, :, lead] > 0, nd, scenario)
    t = scenario.grid()[lead:]
    lin = {k: v for k, v in p.items() if k in model.parameters}
    # + 0.0 turns -0.0 into 0.0 and changes no other value: an element's force is a product with a
    # zero factor where it is idle (a stop not engaged), -0 when the other factor is negative
    sig = {k: v + 0.0 for k, v in sig.items()}
    return NonlinearSimulation(t=t, road=u[lead:], signals=sig, params=p, model=model, scenario=scenario,
                               static_load=np.broadcast_to(model.static_wheel_load(lin), (nd,)).astype(float),
                               counts=counts)


def _counts(names, stepper: _Stepper, on0: np.ndarray, nd: int, scenario: Scenario) -> dict:
    """Stop hits and engaged time, lift-offs and airborne time, over 0 <= t <= duration."""
    end = scenario.steps * scenario.dt
    out: dict[str, Any] = {"events": stepper.events}
    groups = {"stops": [j for j, k in enumerate(names) if k.startswith("stop_")],
              "tire": [j for j, k in enumerate(names) if k == "lift_off"]}
    for group, js in groups.items():
        if not js:
            continue
        rises = np.zeros(nd, int)
        time = np.zeros(nd)
        for j in js:
            for i in range(nd):
                state, since = bool(on0[i, j]), 0.0
                for (di, dj, t, now) in stepper.flips:
                    if di != i or dj != j or t < 0 or t > end:
                        continue
                    if now and not state:
                        rises[i] += 1
                        since = t
                    elif state and not now:
                        time[i] += t - since
                    state = now
                if state:
                    time[i] += end - since
        if group == "stops":
            out["stops"] = {"hits": rises, "time_s": time}
        else:
            out["tire"] = {"lift_offs": rises, "airborne_s": time}
    return out
