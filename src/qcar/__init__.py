"""qcar: quarter-car ride comfort, simulated and optimised (ISO 2631-1, ISO 8608).

The installed distribution holds this one import package. Its physics lives in
:mod:`qcar.models` (the repository's ``models/`` folder) and its optimizer,
drivers and command line in :mod:`qcar.optimizer` (``optimizer/``); the
mapping is declared once, in ``pyproject.toml``.

The Python API (:mod:`qcar.optimizer.api`)::

    import qcar
    sim = qcar.simulate(duration_s=1.0)          # -> Simulation: .metrics, .to_frame(), .plot()
    res = qcar.optimize(duration_s=1.0)          # -> OptimizationResult: .status, .success, .parameters, ...
    front = qcar.pareto("susp_defl", points=5)   # -> Front: .to_frame()
    study = qcar.run_study("studies/paper_variation.toml")   # -> StudyResult

Bad input raises a :class:`qcar.UsageError` (``ParameterError``, ``RoadError`` and
``ScenarioError`` are its subclasses); each validity finding of a result (its
``.warnings``) is also a :class:`qcar.ValidityWarning`.

``import qcar`` stays cheap: these names load their modules (and NumPy, SciPy,
CasADi) on first use.
"""
from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

#: Public names and the module each lives in, loaded on first access (PEP 562).
_API = {
    "simulate": "qcar.optimizer.api", "optimize": "qcar.optimizer.api", "pareto": "qcar.optimizer.api",
    "run_study": "qcar.optimizer.api", "Simulation": "qcar.optimizer.api",
    "OptimizationResult": "qcar.optimizer.api", "Front": "qcar.optimizer.api",
    "StudyResult": "qcar.optimizer.api", "ProblemSpec": "qcar.optimizer.formulation.spec",
    "Scenario": "qcar.models.scenario", "MODELS": "qcar.models.vehicle",
    # every input error is a UsageError (the CLI's exit status 2); the models' own are its subclasses
    "UsageError": "qcar.models.errors", "ParameterError": "qcar.models.errors",
    "RoadError": "qcar.models.errors", "ScenarioError": "qcar.models.errors",
    "ValidityWarning": "qcar.models.validity",
}

__all__ = ["__version__", *_API]


def __getattr__(name: str) -> Any:
    """Load a public name from its module on first access."""
    mod = _API.get(name)
    if mod is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(mod), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
