"""Python API of the optimizer: one call per ``qcar optimize`` run."""
from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from qcar.models.scenario import Scenario
from qcar.models.vehicle import DEFAULT_MODEL

from .collocation import Grid
from .driver import optimize as run_driver
from .output import versions
from .problem import resolve
from .spec import ProblemSpec
from .writers import optimum_document


def optimize(model: str = DEFAULT_MODEL, parameters: Mapping[str, Any] | None = None,
             scenario: Scenario | None = None, objective: str = "wrms",
             design: tuple[str, ...] | list[str] | str | None = None,
             bounds: Mapping[str, Any] | None = None, limits: Mapping[str, Any] | None = None,
             method: str = "collocation", grid: Grid | None = None) -> dict[str, Any]:
    """Solve one design problem and return its ``optimum.json`` document.

    Parameters
    ----------
    model : str
        A model name (:data:`models.vehicle.MODELS`); default the paper's car.
    parameters : mapping, optional
        Vehicle overrides (SI) of the starting design.
    scenario : Scenario, optional
        Default: the paper's.
    objective : str
        ``wrms``, ``vdv``, ``rms``, ``tire-load`` or ``weighted:...``.
    design : sequence or str
        Tuned parameters (default: every tunable parameter of the model).
    bounds, limits : mapping, optional
        As :func:`optimizer.problem.build_problem`.
    method : {"collocation", "shooting"}
    grid : Grid, optional
        Collocation grid.

    Returns
    -------
    dict
        The document, with ``status`` "optimal", "infeasible" or "failed".

    Raises
    ------
    optimizer.errors.UsageError
        On bad options.
    """
    spec = ProblemSpec(model=model, parameters=dict(parameters or {}), scenario=scenario or {},
                       objective=objective, design=design, bounds=dict(bounds or {}),
                       limits=dict(limits or {}), method=method).validate()
    res = run_driver(resolve(spec), method=spec.method, grid=grid)
    return optimum_document(res, versions())
