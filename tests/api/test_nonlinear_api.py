"""The nonlinear elements through the Python API: ``parameters=`` and ``damper_curve=``.

Results are checked against the independent reference of tests/models/test_nonlinear.py.
"""
import numpy as np
import pytest
from conftest import nonlinear_reference
from qcar.models import SEAT3

import qcar

REF = nonlinear_reference()
FIELDS = {"road": "bump:h=0.02,l=0.5", "speed_kmh": 40.0, "duration_s": 1.0, "lead_in_s": 0.1}


def _scenario():
    return qcar.Scenario(**FIELDS)


def _check(sim, P):
    ref, _ = REF.reference(SEAT3, P, _scenario())
    for name in ("seat_acc", "body_acc", "susp_defl", "tire_force", "damper_force"):
        a, b = np.abs(sim.signals[name]).max(), np.abs(ref[name]).max()
        assert abs(a - b) <= 1e-6 * b, (name, a, b)


def test_parameters_take_the_elements():
    P = {**REF.DUAL, **REF.STOPS, "arm_length": 0.35}
    sim = qcar.simulate(parameters=P, **FIELDS)
    _check(sim, P)
    assert "stationary" not in sim.metrics
    assert sim.metrics["parameters"]["b2_rebound"] == P["b2_rebound"]


def test_damper_curve_as_a_pair_and_as_a_file(tmp_path):
    vs, fs = (list(c) for c in zip(*REF.CURVE["damper_curve"]))
    scal = {k: REF.CURVE[k] for k in ("curve_offset", "curve_rebound_scale", "curve_compression_scale")}
    sim = qcar.simulate(parameters=scal, damper_curve=(vs, fs), **FIELDS)
    _check(sim, REF.CURVE)
    path = tmp_path / "dyno.csv"
    path.write_text("velocity,force\n" + "".join(f"{v},{f}\n" for v, f in zip(vs, fs)))
    again = qcar.simulate(parameters=scal, damper_curve=str(path), **FIELDS)
    assert np.array_equal(again.signals["seat_acc"], sim.signals["seat_acc"])
    also = qcar.simulate(parameters={**scal, "damper_curve": list(zip(vs, fs))}, **FIELDS)
    assert np.array_equal(also.signals["seat_acc"], sim.signals["seat_acc"])


def test_the_table_given_twice_is_a_usage_error():
    with pytest.raises(qcar.UsageError, match="twice"):
        qcar.simulate(parameters={"damper_curve": [(-1, -1), (1, 1)]}, damper_curve=([-1, 1], [-1, 1]))


@pytest.mark.parametrize("parameters, curve, word", [
    ({}, ([-1, 0, 1], [-100, 50, 30]), "monotone"),
    ({}, ([-1, 0, 1], [-100, 50, 300]), "pass through"),
    ({}, ([-1, 0, 1], [-100, float("nan"), 300]), "finite"),
    ({"b2": 2000.0}, ([-1, 0, 1], [-100, 0, 300]), "b2"),
    ({"b2_rebound": 2000.0}, ([-1, 0, 1], [-100, 0, 300]), "b2_rebound"),
    ({"stop_gap_compression": -0.01, "stop_k": 1e5}, None, "stop_gap_compression"),
    ({"tire_lift_off": 2}, None, "tire_lift_off"),
    ({"arm_length": 0.04, "rattle_space": 0.05}, None, "rattle_space"),
    ({"arm_length": 0.04, "stop_gap_rebound": 0.05, "stop_k": 1e5}, None, "stop_gap_rebound"),
    ({}, "/nonexistent/dyno.csv", "dyno.csv"),
])
def test_bad_input_is_a_usage_error_before_any_work(parameters, curve, word, tmp_path):
    with pytest.raises(qcar.UsageError, match=word):
        qcar.simulate(parameters=parameters, damper_curve=curve, duration_s=0.2)


def test_arm_beyond_its_reach_is_a_non_finite_result_naming_arm_angle():
    from qcar.optimizer.formulation.errors import NonFiniteResult

    with pytest.raises(NonFiniteResult, match="arm_angle"):
        qcar.simulate(parameters={"arm_length": 0.021}, road="bump:h=0.05,l=0.5", duration_s=1.0)
