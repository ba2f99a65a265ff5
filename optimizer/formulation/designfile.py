"""``design.toml``: one complete vehicle design, written by ``qcar optimize`` and read back.

The form is ``model = "seat3"`` and a ``[parameters]`` table of every vehicle
parameter in SI units, the same table a study's ``[parameters]`` and an
optimize ``--config`` read. ``qcar simulate --design FILE`` simulates it and
``qcar optimize --start FILE`` starts from it. Values are written with
``repr`` (the shortest text that reads back to the same float), so a design
round-trips exactly. A car with nonlinear elements lists them after the model's
parameters; its measured damper table is written inline as ``damper_curve =
[[v, F], ...]`` (m/s, N), or read from ``[damper] curve = "FILE.csv"`` (relative to the
design file). A controlled car names its law in ``control = "LAW:NAME=VALUE,..."`` (the spec of
``--control``, its gains exact), so that ``qcar simulate --design FILE`` replays the same car.
"""
from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from qcar.models.parameters import DESCRIPTIONS, NONLINEAR_DESCRIPTIONS, NONLINEAR_UNITS, UNITS, curve_arrays
from qcar.models.vehicle import DEFAULT_MODEL, get_model

from .errors import UsageError

#: File name written beside ``optimum.json``.
NAME = "design.toml"


def text(model: str, params: Mapping[str, float], header: str = "", control: Any = None) -> str:
    """The TOML text of a design (deterministic: the model's parameter order); ``control``, a
    :class:`models.control.ControlSpec` other than passive, is written as its spec."""
    mdl = get_model(model)
    lines = [f"# {line}" for line in header.splitlines()] if header else []
    lines += ["# SI units. Use: qcar simulate --design FILE, qcar optimize --start FILE,",
              "# or copy the parameters table below into a study.",
              f'model = "{mdl.name}"']
    if control is not None and not control.passive:
        lines.append(f'control = "{control}"  # the control law and its gains (SI)')
    lines += ["", "[parameters]"]
    table = params.get("damper_curve")
    if table is not None:
        table = curve_arrays(table)
    for name in mdl.parameters:
        if name == "b2" and table is not None:
            continue  # the measured table replaces b2 v
        lines.append(f"{name} = {float(params[name])!r}  # {UNITS[name]}, {DESCRIPTIONS[name]}")
    for name in NONLINEAR_UNITS:  # the nonlinear elements the design has, in their declared order
        if name in params and name != "damper_curve":
            lines.append(f"{name} = {float(params[name])!r}  # {NONLINEAR_UNITS[name]}, "
                         f"{NONLINEAR_DESCRIPTIONS[name]}")
    if table is not None:
        lines.append(f"# {NONLINEAR_DESCRIPTIONS['damper_curve']} (m/s, N)")
        lines.append("damper_curve = [" + ", ".join(f"[{float(v)!r}, {float(f)!r}]" for v, f in zip(*table))
                     + "]")
    return "\n".join(lines) + "\n"


def set_line(params: Mapping[str, float], names: tuple[str, ...] | None = None) -> str:
    """The equivalent ``--set NAME=VALUE ...`` options (``names``, or every parameter)."""
    return " ".join(f"--set {n}={float(params[n])!r}" for n in (names or tuple(params)))


def read(path: str | Path, model: str | None = None) -> tuple[str, dict[str, Any]]:
    """Read a design file: ``(model name, {parameter: value})`` (:func:`load` without its control)."""
    return load(path, model)[:2]


def load(path: str | Path, model: str | None = None) -> tuple[str, dict[str, Any], Any]:
    """Read a design file: ``(model name, {parameter: value}, control)``, the control a
    :class:`models.control.ControlSpec` (passive when the file names none).

    Parameters
    ----------
    path : str or Path
        The TOML file.
    model : str, optional
        The model the caller uses; a file for another model is an error.

    Raises
    ------
    UsageError
        A missing or malformed file, an unknown key or parameter, a
        non-numeric value or a model mismatch (one line, naming the file).
    """
    from .spec import parameter_value, read_toml

    p = Path(path)
    data = read_toml(p, "design file")
    for k in data:
        if k not in ("model", "control", "parameters", "damper"):
            raise UsageError(f"{p}: unknown key '{k}' in a design file (model, control, [parameters], "
                             "[damper])")
    from qcar.models import control as control_laws

    try:
        control = control_laws.check_simulable(control_laws.parse(data.get("control", "passive")))
    except UsageError as exc:
        raise UsageError(f"{p}: {exc}") from None
    name = data.get("model", model or DEFAULT_MODEL)
    if not isinstance(name, str):
        raise UsageError(f"{p}: model must be a string")
    try:
        mdl = get_model(name)
    except ValueError as exc:
        raise UsageError(f"{p}: {exc}") from None
    if model is not None and mdl.name != model:
        raise UsageError(f"{p} is a design for model {mdl.name}, not {model}; "
                         f"use --model {mdl.name} or leave --model out")
    table = data.get("parameters")
    if not isinstance(table, dict) or not table:
        raise UsageError(f"{p}: needs a [parameters] table")
    out: dict[str, Any] = {}
    known = mdl.parameters + tuple(n for n in NONLINEAR_UNITS if mdl.seat_elements or n != "b1_rebound")
    for k, v in table.items():
        if k not in known:
            raise UsageError(f"{p}: unknown parameter '{k}' for {mdl.name} "
                             f"(known: {', '.join(known)})")
        try:
            out[k] = parameter_value(k, v)
        except UsageError as exc:
            raise UsageError(f"{p}: {exc}") from None
    if "damper" in data:
        from . import dampercurve

        if "damper_curve" in out:
            raise UsageError(f"{p}: the damper table is given twice ([damper] curve and "
                             "[parameters] damper_curve)")
        out["damper_curve"] = dampercurve.from_table(data["damper"], p.parent, str(p))
    return mdl.name, out, control
