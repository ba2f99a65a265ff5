"""``qcar model``: the parameters of a model, their units, nominal values and bounds, and its modes."""
from __future__ import annotations

import argparse

from ..formulation.options import add_model

DESCRIPTION = (
    "Print a model's parameters with their units, nominal values (the paper's) and the default "
    "optimisation bounds of the tunable ones, as qcar optimize uses them for the design shown "
    "(0.5x-2x the value in use; 0 to 2x nominal for a value of 0), then the undamped and damped "
    "eigenfrequencies (Hz) and damping ratios of the design (nominal, or --design FILE / --set)."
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
    from qcar.models.parameters import DESCRIPTIONS, UNITS

    from ..formulation.options import model_and_params
    from ..formulation.spec import default_bounds
    from .simulate import design_params

    model, params = model_and_params(args, *design_params(args))
    found = modes(model, params)  # before printing: a model that overflows prints nothing
    print(f"{model.name}: {model.title}")
    print(f"  {'name':<5s} {'unit':<6s} {'nominal':>10s} {'value':>12s} {'bounds':>20s}  meaning")
    for n in model.parameters:
        nom = model.nominal[n]
        # the bounds qcar optimize uses for this design (from the value in use, as it starts there)
        bounds = ("{:g}:{:g}".format(*default_bounds(model, n, params[n])) if n in model.tunable
                  else "fixed")
        print(f"  {n:<5s} {UNITS[n]:<6s} {nom:>10g} {params[n]:>12.6g} {bounds:>20s}  {DESCRIPTIONS[n]}")
    print(f"  static wheel load {float(model.static_wheel_load(params)):.6g} N")
    print("modes (|lambda|/2pi, damped Im(lambda)/2pi, damping ratio):")
    for i, (fn, fd, zeta) in enumerate(found, 1):
        zeta = 0.0 if abs(zeta) < 5e-5 else zeta  # an undamped mode: 0, never -0.0000
        print(f"  {i}: {fn:8.4f} Hz  {fd:8.4f} Hz  zeta {zeta:.4f}")
    return 0
