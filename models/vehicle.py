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

from .parameters import G0, UNITS, validate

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


def _seat3_accelerations(p: Params, q, v, xr, vr):
    x1, x2, x3 = q
    v1, v2, v3 = v
    f_seat = p["k1"] * (x1 - x2) + p["b1"] * (v1 - v2)
    f_susp = p["k2"] * (x2 - x3) + p["b2"] * (v2 - v3)
    # The physical sign (paper's eq. 3 has -kt): the tyre pulls the wheel to the road.
    f_tire = p["kt"] * (x3 - xr) + p["bt"] * (v3 - vr)
    return [-f_seat / p["mp"], (f_seat - f_susp) / p["ms"], (f_susp - f_tire) / p["mu"]]


def _seat3_outputs(p: Params, q, v, a, xr, vr) -> dict:
    return {
        "seat_disp": q[0], "seat_vel": v[0], "seat_acc": a[0],
        "body_disp": q[1], "body_vel": v[1], "body_acc": a[1],
        "wheel_disp": q[2], "wheel_vel": v[2], "wheel_acc": a[2],
        "seat_defl": q[0] - q[1], "susp_defl": q[1] - q[2], "tire_defl": q[2] - xr,
        "tire_force": p["kt"] * (q[2] - xr) + p["bt"] * (v[2] - vr),
    }


def _qc2_accelerations(p: Params, q, v, xr, vr):
    x2, x3 = q
    v2, v3 = v
    f_susp = p["k2"] * (x2 - x3) + p["b2"] * (v2 - v3)
    f_tire = p["kt"] * (x3 - xr) + p["bt"] * (v3 - vr)
    return [-f_susp / p["ms"], (f_susp - f_tire) / p["mu"]]


def _qc2_outputs(p: Params, q, v, a, xr, vr) -> dict:
    # No seat: the occupant rides rigidly on the body, so seat signals are the body's.
    return {
        "seat_disp": q[0], "seat_vel": v[0], "seat_acc": a[0],
        "body_disp": q[0], "body_vel": v[0], "body_acc": a[0],
        "wheel_disp": q[1], "wheel_vel": v[1], "wheel_acc": a[1],
        "seat_defl": 0.0 * q[0], "susp_defl": q[0] - q[1], "tire_defl": q[1] - xr,
        "tire_force": p["kt"] * (q[1] - xr) + p["bt"] * (v[1] - vr),
    }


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

    def total_mass(self, p: Params):
        """Mass carried by the tyre (kg)."""
        return sum(p[m] for m in self.masses)

    def static_wheel_load(self, p: Params):
        """Static tyre load (N): total mass times g."""
        return self.total_mass(p) * G0

    def rhs(self, p: Params, x, xr, vr) -> list:
        """State derivative ``[velocities, accelerations]`` for any numeric type.

        ``x`` is a sequence of states; works with CasADi symbols.
        """
        n = self.ndof
        q, v = list(x[:n]), list(x[n:])
        return v + list(self.accelerations(p, q, v, xr, vr))

    def signals(self, p: Params, x, xr, vr) -> dict:
        """All :data:`OUTPUTS` as expressions of the state and the road."""
        n = self.ndof
        q, v = list(x[:n]), list(x[n:])
        a = self.accelerations(p, q, v, xr, vr)
        return self.output_map(p, q, v, a, xr, vr)

    def matrices(self, p: Params, outputs: tuple[str, ...] = OUTPUTS) -> StateSpace:
        """Numeric state-space matrices for one or many parameter sets.

        The equations are linear, so each column is the equations evaluated
        on a unit vector; nothing is written twice.
        """
        pv = self.params(p)
        nd = max([np.size(val) for val in pv.values()] + [1])
        pv = {k: np.broadcast_to(np.asarray(val, float), (nd,)) for k, val in pv.items()}
        n = self.nstates
        zero = np.zeros(nd)

        def evaluate(x, xr, vr):
            dx = self.rhs(pv, x, xr, vr)
            y = self.signals(pv, x, xr, vr)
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
        return StateSpace(np.stack(cols_a, -1), b0, b1, np.stack(cols_c, -1), d0, d1, outputs)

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
