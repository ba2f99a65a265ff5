"""``design.toml``: one complete vehicle design, written by ``qcar optimize`` and read back.

The form is ``model = "seat3"`` and a ``[parameters]`` table of every vehicle
parameter in SI units, the same table a study's ``[parameters]`` and an
optimize ``--config`` read. ``qcar simulate --design FILE`` simulates it and
``qcar optimize --start FILE`` starts from it. Values are written with
``repr`` (the shortest text that reads back to the same float), so a design
round-trips exactly.
"""
from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from qcar.models.parameters import DESCRIPTIONS, UNITS
from qcar.models.vehicle import DEFAULT_MODEL, get_model

from .errors import UsageError

#: File name written beside ``optimum.json``.
NAME = "design.toml"


def text(model: str, params: Mapping[str, float], header: str = "") -> str:
    """The TOML text of a design (deterministic: the model's parameter order)."""
    mdl = get_model(model)
    lines = [f"# {line}" for line in header.splitlines()] if header else []
    lines += ["# SI units. Use: qcar simulate --design FILE, qcar optimize --start FILE,",
              "# or copy the parameters table below into a study.",
              f'model = "{mdl.name}"', "", "[parameters]"]
    for name in mdl.parameters:
        lines.append(f"{name} = {float(params[name])!r}  # {UNITS[name]}, {DESCRIPTIONS[name]}")
    return "\n".join(lines) + "\n"


def set_line(params: Mapping[str, float], names: tuple[str, ...] | None = None) -> str:
    """The equivalent ``--set NAME=VALUE ...`` options (``names``, or every parameter)."""
    return " ".join(f"--set {n}={float(params[n])!r}" for n in (names or tuple(params)))


def read(path: str | Path, model: str | None = None) -> tuple[str, dict[str, float]]:
    """Read a design file: ``(model name, {parameter: value})``.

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
    from .spec import read_toml, to_float

    p = Path(path)
    data = read_toml(p, "design file")
    for k in data:
        if k not in ("model", "parameters"):
            raise UsageError(f"{p}: unknown key '{k}' in a design file (model, [parameters])")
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
    out: dict[str, float] = {}
    for k, v in table.items():
        if k not in mdl.parameters:
            raise UsageError(f"{p}: unknown parameter '{k}' for {mdl.name} "
                             f"(known: {', '.join(mdl.parameters)})")
        try:
            out[k] = to_float(v, f"parameter {k}")
        except UsageError as exc:
            raise UsageError(f"{p}: {exc}") from None
    return mdl.name, out
