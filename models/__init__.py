"""qcar physics: quarter-car models, roads, ISO 2631-1 comfort, simulation.

This package never imports :mod:`optimizer`.

The names below load on first use (PEP 562): importing a submodule such as
``qcar.models.parameters`` (the CLI's error types) must not pull in the
simulator and its numerical libraries, so that ``qcar --help`` starts fast.
"""
from __future__ import annotations

import importlib
import sys
import types
from typing import Any

_EXPORTS = {
    "Scenario": "scenario", "Simulation": "simulate", "simulate": "simulate",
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


class _Package(types.ModuleType):
    """The package's module type: ``simulate`` is always the function.

    The submodule ``qcar.models.simulate`` shares the function's name, and the
    import system binds a loaded submodule as an attribute of its package.
    Eager imports rebound the name to the function afterwards; lazily, this
    property does: it ignores the import system's binding of the module.
    """

    @property
    def simulate(self):
        """:func:`qcar.models.simulate.simulate`."""
        return self.__dict__.get("_simulate") or importlib.import_module(f"{__name__}.simulate").simulate

    @simulate.setter
    def simulate(self, value) -> None:
        if not isinstance(value, types.ModuleType):  # a deliberate override (e.g. a test's patch)
            self.__dict__["_simulate"] = value


sys.modules[__name__].__class__ = _Package
