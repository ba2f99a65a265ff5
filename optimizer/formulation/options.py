"""Command-line options shared by the qcar commands, and their parsing."""
from __future__ import annotations

import argparse
import operator
import os
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from qcar.models.vehicle import DEFAULT_MODEL, MODELS, VehicleModel, get_model, model_help

from .errors import UsageError
from .spec import TABLE_PARAMETER, ProblemSpec, split_parameters, to_float

__all__ = ["add_model", "add_scenario", "check_jobs", "model_and_params", "parse_assignments",
           "parse_float", "parse_float_pair", "scenario_from", "split_parameters", "to_float"]

if TYPE_CHECKING:
    from qcar.models.scenario import Scenario

# Every command's parser is built from this module, and ``qcar --help`` needs
# only the model registry and the spec's key table (numpy, nothing heavier).


def add_scenario(parser: argparse.ArgumentParser) -> None:
    """``--road --speed --duration --seed --dt --lead-in``."""
    g = parser.add_argument_group("scenario (default: the paper's, 40 km/h for 4 s on ISO 8608 class C)")
    g.add_argument("--road", metavar="SPEC", default=None,
                   help="road: iso8608:C | bump:h=M,l=M | step:h=M | sine:a=M,wl=M | csv:PATH "
                        "(heights and lengths in m; default iso8608:C)")
    g.add_argument("--speed", metavar="KMH", type=float, default=None,
                   help="forward speed in km/h (default 40)")
    g.add_argument("--duration", metavar="S", type=float, default=None,
                   help="evaluated duration in s (default 4)")
    g.add_argument("--seed", metavar="N", type=int, default=None,
                   help="random-road phase seed (default 1)")
    g.add_argument("--dt", metavar="S", type=float, default=None,
                   help="sample step in s (default 0.001)")
    g.add_argument("--lead-in", metavar="S", type=float, default=None, dest="lead_in",
                   help="settling lead-in before t = 0 in s, simulated and discarded (default 5)")


#: ``--option`` (argparse dest) -> Scenario field.
SCENARIO_OPTIONS = (("road", "road"), ("speed", "speed_kmh"), ("duration", "duration_s"),
                    ("seed", "seed"), ("dt", "dt"), ("lead_in", "lead_in_s"))


def scenario_fields(args: argparse.Namespace) -> dict[str, Any]:
    """The Scenario fields given on the command line (none given: empty)."""
    return {name: getattr(args, opt) for opt, name in SCENARIO_OPTIONS
            if getattr(args, opt, None) is not None}


def scenario_from(args: argparse.Namespace, base: dict[str, Any] | None = None) -> Scenario:
    """A validated :class:`Scenario` (its road parsed) from CLI options over ``base`` fields."""
    return ProblemSpec(scenario={**(base or {}), **scenario_fields(args)}).make_scenario()


def check_jobs(value: Any) -> int | None:
    """``--jobs N``: None (the default) or a whole number >= 1, else a one-line :class:`UsageError`."""
    if value is None:
        return None
    try:  # int and numpy's integers; never a bool (numpy's either)
        if isinstance(value, bool) or "bool" in type(value).__name__:
            raise TypeError
        value = operator.index(value)
    except TypeError:
        raise UsageError(f"--jobs must be a whole number >= 1, got {value!r}") from None
    if value < 1:
        raise UsageError(f"--jobs must be >= 1, got {value}")
    return int(value)


def add_out(parser: argparse.ArgumentParser, default: str = "a new folder under results/") -> None:
    """``--out DIR`` and ``--overwrite``."""
    parser.add_argument("--out", metavar="DIR", default=None, help=f"output folder (default: {default})")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace a non-empty --out (the old folder stays intact until the new "
                             "one is complete, then the whole folder is swapped; never merged)")


def add_control(parser: argparse.ArgumentParser) -> None:
    """``--control SPEC``: the suspension's control law (models.control)."""
    parser.add_argument("--control", metavar="SPEC", default=None,
                        help="control law (SI gains): passive (default) | skyhook:c_sky=2500,c_min=300,"
                             "c_max=4000 (N s/m) | groundhook:c_ground=..,c_min=..,c_max=.. | "
                             "hybrid:c_sky=..,c_ground=..,c_min=..,c_max=.. | lqr:w_susp=..,w_tire=..,"
                             "w_force=..[,force_max=N] | active-bound:force_max=N[,rate_max=N/s] | "
                             "semi-active-bound:c_min=..,c_max=..")


def add_model(parser: argparse.ArgumentParser, with_set: bool = True) -> None:
    """``--model`` and ``--set NAME=VALUE``."""
    parser.add_argument("--model", choices=tuple(MODELS), default=None,
                        help=model_help())
    if with_set:
        parser.add_argument("--set", metavar="NAME=VALUE", action="append", default=[],
                            help="override a vehicle parameter, SI units: masses mp ms mu (kg), "
                                 "stiffnesses k1 k2 kt (N/m), dampings b1 b2 bt (N s/m); or set a "
                                 "travel to check, rattle_space (suspension) and seat_rattle_space (m); "
                                 "or a nonlinear element: b2_rebound b1_rebound (N s/m), "
                                 "stop_gap_compression stop_gap_rebound (m), stop_k (N/m), "
                                 "tire_lift_off (0 or 1), arm_length (m), curve_offset (N), "
                                 "curve_rebound_scale curve_compression_scale (-); repeatable "
                                 "(qcar model lists them all)")
        parser.add_argument("--damper-curve", metavar="FILE", default=None, dest="damper_curve",
                            help="measured damper curve replacing b2 v: a CSV with the header "
                                 "velocity,force (m/s, N, extension positive), monotone, linear between "
                                 "points and extrapolated beyond")


def parse_assignments(items: list[str], option: str) -> dict[str, str]:
    """``["a=1", "b=2"]`` to ``{"a": "1", "b": "2"}``; one-line error otherwise."""
    out: dict[str, str] = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name.strip() or not value.strip():
            raise UsageError(f"{option} expects NAME=VALUE, got '{item}'")
        out[name.strip()] = value.strip()
    return out


def parse_float(text: str, what: str) -> float:
    """Command-line text to a finite float (``--set k2=20000``, ``--limit``, ``--sigma``).

    The text form belongs to the command line only: files and the Python API give
    numbers, checked by :func:`optimizer.formulation.spec.to_float`, which refuses a string.
    """
    try:
        v = float(text)
    except (TypeError, ValueError):
        raise UsageError(f"{what} must be a number, got '{text}'") from None
    return to_float(v, what)  # finite


def parse_float_pair(text: str, what: str) -> tuple[float, float]:
    """``"LO:HI"`` command-line text (``--bounds``, ``--range``) to two floats; their order and
    range are checked with the files' pairs by :func:`optimizer.formulation.spec.parse_pair`."""
    lo, sep, hi = text.partition(":")
    if not sep:
        raise UsageError(f"{what} must be LO:HI, got '{text}'")
    return parse_float(lo, f"lower {what}"), parse_float(hi, f"upper {what}")


def model_and_params(args: argparse.Namespace, base: dict[str, float] | None = None,
                     base_model: str | None = None) -> tuple[VehicleModel, dict[str, float]]:
    """The model and its validated parameters from ``--model`` and ``--set`` over ``base``.

    ``base_model`` (a design file's model) applies when ``--model`` is not
    given. The travel limits ``rattle_space`` and ``seat_rattle_space`` (m)
    are not vehicle parameters: see :func:`rattle_from`. ``--damper-curve FILE``
    gives the damper table (over one in ``base``).
    """
    from .spec import car_parameters

    model = get_model(args.model or base_model or DEFAULT_MODEL)
    over, _ = split_sets(args, base)
    return model, car_parameters(model, over)


def parse_sets(args: argparse.Namespace) -> dict[str, Any]:
    """``--set NAME=VALUE`` as numbers (vehicle parameters and travel limits alike), and the
    damper table of ``--damper-curve FILE``."""
    # command-line text becomes numbers here; a file's values must already be numbers
    sets = {}
    for k, v in parse_assignments(getattr(args, "set", []) or [], "--set").items():
        if k == TABLE_PARAMETER:
            raise UsageError("--set damper_curve is not a number: give the table with --damper-curve "
                             "FILE (a CSV velocity,force)")
        sets[k] = parse_float(v, f"--set {k}")
    table = {}
    if getattr(args, "damper_curve", None):
        from . import dampercurve

        table[TABLE_PARAMETER] = dampercurve.read(args.damper_curve)
    return {**sets, **table}


def split_sets(args: argparse.Namespace, base: Mapping[str, Any] | None = None,
               ) -> tuple[dict[str, Any], dict[str, float]]:
    """``--set`` and ``--damper-curve`` over ``base`` (a design file's parameters) as (vehicle
    parameter overrides, travel limits in m)."""
    return split_parameters({**(base or {}), **parse_sets(args)})


def rattle_from(args: argparse.Namespace) -> dict[str, float]:
    """The ``rattle_space`` / ``seat_rattle_space`` limits (m) given with ``--set``."""
    return split_sets(args)[1]


def input_files(args: argparse.Namespace, *more: str | None) -> tuple[str, ...]:
    """The files a run reads, named on its command line (``--config``, ``--start``, a
    ``csv:`` road, ``--damper-curve``, and ``more``, e.g. ``qcar simulate --design FILE`` or
    a TOML file's ``[damper] curve``): ``--overwrite`` of a
    folder that holds one of them is refused (:func:`optimizer.outputs.output.check_out`)."""
    road = getattr(args, "road", None) or ""
    names = [getattr(args, "config", None), getattr(args, "start", None),
             road[len("csv:"):] if road.startswith("csv:") else None,
             getattr(args, "damper_curve", None), *more]
    return tuple(str(n) for n in names if n and os.path.exists(n))
