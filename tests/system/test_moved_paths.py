"""The optimizer's former flat module paths (``qcar.optimizer.driver`` ...) still import:
each is the moved module itself, so patching either name patches the one module."""
import importlib
import subprocess
import sys

import pytest
import qcar.optimizer
from qcar.optimizer import MOVED


@pytest.mark.parametrize("old", sorted(MOVED))
def test_a_former_path_is_the_moved_module(old):
    new = importlib.import_module(MOVED[old])
    assert importlib.import_module(old) is new
    assert sys.modules[old] is new
    parent, _, leaf = old.rpartition(".")
    assert getattr(importlib.import_module(parent), leaf) is new
    # the module keeps its own name and spec (pickling and reloads see the new path)
    assert new.__name__ == MOVED[old] and new.__spec__.name == MOVED[old]


def test_every_import_form_of_a_former_path():
    import qcar.optimizer.driver
    from qcar.optimizer import driver
    from qcar.optimizer.driver import OptimizationRun
    from qcar.optimizer.optimization import driver as moved
    assert driver is moved is qcar.optimizer.driver
    assert OptimizationRun is moved.OptimizationRun


def test_patching_the_former_path_patches_the_module(monkeypatch):
    from qcar.optimizer.formulation import spec

    monkeypatch.setattr("qcar.optimizer.spec.global_plan", "patched")
    assert spec.global_plan == "patched"


def test_a_former_path_imports_first_in_a_fresh_process():
    code = ("import qcar.optimizer.problem as p, qcar.optimizer.formulation.problem as q, sys; "
            "assert p is q; assert 'qcar.optimizer.collocation' not in sys.modules; print('ok')")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stderr


def test_an_unknown_name_is_still_an_error():
    with pytest.raises(ModuleNotFoundError):
        importlib.import_module("qcar.optimizer.no_such_module")
    with pytest.raises(AttributeError):
        qcar.optimizer.no_such_module  # noqa: B018


def test_models_simulate_is_the_function_only():
    """The exact LTI simulator module is ``qcar.models.linear``; ``qcar.models.simulate`` is its
    function, whatever was imported before (no module of that name shadows it)."""
    import qcar.models
    import qcar.models.linear as linear

    assert qcar.models.simulate is linear.simulate and callable(qcar.models.simulate)
    assert qcar.models.Simulation is linear.Simulation
    with pytest.raises(ModuleNotFoundError):
        importlib.import_module("qcar.models.simulate")
    assert qcar.models.simulate is linear.simulate
