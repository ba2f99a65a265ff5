"""qcar drivers: CasADi transcription, optimize / pareto / study, and the CLI.

The modules sit in folders, one per layer (see ``tests/test_architecture.py``):
``formulation/``, ``execution/``, ``solvers/``, ``optimization/``, ``outputs/``,
``pareto/``, ``study/`` and ``commands/``, with ``api.py`` and ``cli.py`` at the face.

Their former flat paths keep working: ``import qcar.optimizer.driver`` (or ``from
qcar.optimizer import driver``) gives the module ``qcar.optimizer.optimization.driver``
itself, the same object under both names, so that patching either patches the one module
(and ``qcar.optimizer.study.runner`` is ``qcar.optimizer.study.cases``).
"""
from __future__ import annotations

import importlib
import sys
from importlib.abc import Loader, MetaPathFinder
from importlib.machinery import ModuleSpec

from qcar import __version__

__all__ = ["__version__"]

#: Former module path -> the module's path now (the flat layout before the folders).
MOVED = {
    f"{__name__}.{old}": f"{__name__}.{folder}.{old}"
    for folder, olds in {
        "formulation": ["errors", "objectives", "statistic", "scenarios", "bounds", "spec", "problem",
                        "config", "options", "designfile"],
        "execution": ["process", "progress", "executor"],
        "solvers": ["solution", "sobol", "start_state", "collocation", "shooting", "lockstep", "lyapunov",
                    "multirecord", "methods", "backoff", "globalsearch", "frontseed"],
        "optimization": ["driver", "multicase", "validation"],
        "outputs": ["writers", "output", "plots", "figures", "runreport"],
    }.items()
    for old in olds
}
MOVED[f"{__name__}.study.runner"] = f"{__name__}.study.cases"


class _MovedFinder(MetaPathFinder, Loader):
    """Imports a former module path as the module it moved to (no second copy)."""

    qcar_moved = True

    def __init__(self) -> None:
        self._own: dict[str, ModuleSpec] = {}

    def find_spec(self, fullname, path=None, target=None):
        if fullname not in MOVED:
            return None
        return ModuleSpec(fullname, self)

    def create_module(self, spec):
        module = importlib.import_module(MOVED[spec.name])
        self._own[spec.name] = module.__spec__
        return module

    def exec_module(self, module) -> None:
        # the import system set the alias's spec on the module: give it back its own
        module.__spec__ = self._own.pop(module.__spec__.name)


def __getattr__(name: str):
    """``qcar.optimizer.driver`` as an attribute: the moved module."""
    if f"{__name__}.{name}" in MOVED:
        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


# one finder however often this package is imported afresh (the architecture test does)
sys.meta_path[:] = [f for f in sys.meta_path if not getattr(f, "qcar_moved", False)] + [_MovedFinder()]
