"""qcar physics: quarter-car models, roads, ISO 2631-1 comfort, simulation.

This package never imports :mod:`optimizer`.

The names below load on first use (PEP 562): importing a submodule such as
``qcar.models.parameters`` (the CLI's error types) must not pull in the
simulator and its numerical libraries, so that ``qcar --help`` starts fast.
"""
from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "Scenario": "scenario", "Simulation": "linear", "simulate": "linear",
    "stationary_rms": "stationary", "MODELS": "vehicle", "QC2": "vehicle", "SEAT3": "vehicle",
    "VehicleModel": "vehicle", "get_model": "vehicle",
}

__all__ = ["MODELS", "QC2", "SEAT3", "Scenario", "Simulation", "VehicleModel",
           "get_model", "simulate", "stationary_rms"]


def __getattr__(name: str) -> Any:
    """Load an exported name from its submodule on first access."""
    mod = _EXPORTS.get(name)
    if mod is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{mod}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))

