"""``qcar model``: the parameters of a model, their units, nominal values and bounds, and its modes."""
from __future__ import annotations

import argparse

from ..formulation.options import add_model

DESCRIPTION = (
    "Print a model's parameters with their units, nominal values (the paper's) and the default "
    "optimisation bounds of the tunable ones, as qcar optimize uses them for the design shown "
    "(0.5x-2x the value in use; 0 to 2x nominal for a value of 0), then the undamped and damped "
    "eigenfrequencies (Hz) and damping ratios of the design (nominal, or --design FILE / --set); "
    "then the nonlinear elements (dual-rate dampers, damper curve, bump stops, tyre lift-off, lower "
    "control arm) with their units and the values set. A car with nonlinear elements shows the "
    "modes of the car linearised with its compression rates, labelled so."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``qcar model``."""
    add_model(p)
    p.add_argument("--design", metavar="FILE", default=None,
                   help="show the modes of the design in FILE (design.toml) instead of nominal")


def modes(model, params) -> list[tuple[float, float, float]]:
    """``(|lambda|/2pi Hz, Im(lambda)/2pi Hz, damping ratio)`` of each mode, slowest first.

    Complex pairs count once; a real (overdamped) pole gives a damped frequency of 0.
    """
    import numpy as np

    from ..formulation.errors import NonFiniteResult

    a = model.matrices(params, ("seat_acc",)).A[0]
    if not np.all(np.isfinite(a)):  # a valid but extreme value, e.g. mu = 1e-320: 1/mu is inf
        raise NonFiniteResult("metric modes is not finite: the state matrix overflowed for these "
                              "parameters (e.g. 1/mu); nothing printed")
    lam = np.linalg.eigvals(a)
    lam = lam[lam.imag >= 0]
    out = [(abs(x) / (2 * np.pi), x.imag / (2 * np.pi), -x.real / abs(x)) for x in lam]
    return sorted(out)


def run(args: argparse.Namespace) -> int:
    """Run ``qcar model``."""
    from qcar.models.nonlinear import compression_rates, is_nonlinear
    from qcar.models.parameters import DESCRIPTIONS, NONLINEAR_DESCRIPTIONS, NONLINEAR_UNITS, UNITS

    from ..formulation.options import model_and_params
    from ..formulation.spec import default_bounds
    from .simulate import design_params

    model, params = model_and_params(args, *design_params(args))
    nonlinear = is_nonlinear({k: v for k, v in params.items() if k != "tire_lift_off" or v})
    linear = compression_rates(model, params)
    found = modes(model, linear)  # before printing: a model that overflows prints nothing
    table = params.get("damper_curve")
    print(f"{model.name}: {model.title}")
    print(f"  {'name':<5s} {'unit':<6s} {'nominal':>10s} {'value':>12s} {'bounds':>20s}  meaning")
    for n in model.parameters:
        nom = model.nominal[n]
        if n == "b2" and table is not None:
            print(f"  {n:<5s} {UNITS[n]:<6s} {nom:>10g} {'table':>12s} {'fixed':>20s}  {DESCRIPTIONS[n]}: "
                  "replaced by the damper curve")
            continue
        # the bounds qcar optimize uses for this design (from the value in use, as it starts there)
        bounds = ("{:g}:{:g}".format(*default_bounds(model, n, params[n])) if n in model.tunable
                  else "fixed")
        print(f"  {n:<5s} {UNITS[n]:<6s} {nom:>10g} {params[n]:>12.6g} {bounds:>20s}  {DESCRIPTIONS[n]}")
    print(f"  static wheel load {float(model.static_wheel_load(params)):.6g} N")
    if nonlinear:
        print("modes of the car linearised about its static state with the compression rates "
              "(b1, b2 as in compression; stops and lift-off idle):")
        print("  (|lambda|/2pi, damped Im(lambda)/2pi, damping ratio)")
    else:
        print("modes (|lambda|/2pi, damped Im(lambda)/2pi, damping ratio):")
    for i, (fn, fd, zeta) in enumerate(found, 1):
        zeta = 0.0 if abs(zeta) < 5e-5 else zeta  # an undamped mode: 0, never -0.0000
        print(f"  {i}: {fn:8.4f} Hz  {fd:8.4f} Hz  zeta {zeta:.4f}")
    print("nonlinear elements (- not fitted; --set NAME=VALUE, [parameters], --damper-curve FILE):")
    for n, unit in NONLINEAR_UNITS.items():
        if n == "b1_rebound" and not model.seat_elements:
            continue
        if n == "damper_curve":
            shown = "-" if table is None else f"{len(table[0])} points"
        else:
            shown = f"{float(params[n]):.6g}" if n in params else "-"
        print(f"  {n:<23s} {unit:<7s} {shown:>12s}  {NONLINEAR_DESCRIPTIONS[n]}")
    if table is not None:
        print(f"  damper curve: {float(table[0][0]):g} to {float(table[0][-1]):g} m/s, "
              f"{float(table[1][0]):g} to {float(table[1][-1]):g} N; compression slope at 0 m/s "
              f"{linear['b2']:.6g} N s/m (with curve_compression_scale)")
    return 0
