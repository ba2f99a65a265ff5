"""Vehicle models: eigenfrequencies and parameter validation.

Reference for the undamped modes: mass and stiffness matrices written here by
hand from the paper's equations (1)-(3) with the corrected tyre sign, solved
with scipy.linalg.eigh; the damped figures 1.1 / 2.0 / 10.8 Hz are the
issue's (seat, body, wheel hop of the nominal 3-DOF).
"""
import math

import numpy as np
import pytest
from qcar.models import QC2, SEAT3, get_model
from qcar.models.parameters import ParameterError
from scipy.linalg import eigh


def model_freqs(model, overrides):
    lam = np.linalg.eigvals(model.matrices(overrides).A[0])
    return np.sort(np.abs(lam[lam.imag > 0])) / (2 * math.pi), lam


def test_nominal_seat3_eigenfrequencies():
    f, lam = model_freqs(SEAT3, {})
    assert f.size == 3
    assert np.all(lam.real < 0)  # the corrected tyre sign makes it stable
    for got, want in zip(f, (1.1, 2.0, 10.8)):
        assert got == pytest.approx(want, rel=0.02)


@pytest.mark.parametrize("over", [{}, {"mp": 60.0, "k1": 12000.0, "k2": 30000.0, "kt": 150000.0},
                                  {"ms": 250.0, "mu": 60.0}])
def test_undamped_seat3_modes_match_hand_written_k_and_m(over):
    p = {**SEAT3.nominal, **over, "b1": 0.0, "b2": 0.0}
    mass = np.diag([p["mp"], p["ms"], p["mu"]])
    k1, k2, kt = p["k1"], p["k2"], p["kt"]
    stiff = np.array([[k1, -k1, 0.0],
                      [-k1, k1 + k2, -k2],
                      [0.0, -k2, k2 + kt]])
    ref = np.sqrt(eigh(stiff, mass, eigvals_only=True)) / (2 * math.pi)
    got, lam = model_freqs(SEAT3, {**over, "b1": 0.0, "b2": 0.0})
    assert np.allclose(lam.real, 0.0, atol=1e-8 * np.abs(lam).max())
    assert np.allclose(got, ref, rtol=1e-10)


def test_undamped_qc2_modes_match_hand_written_k_and_m():
    p = QC2.nominal
    mass = np.diag([p["ms"], p["mu"]])
    stiff = np.array([[p["k2"], -p["k2"]], [-p["k2"], p["k2"] + p["kt"]]])
    ref = np.sqrt(eigh(stiff, mass, eigvals_only=True)) / (2 * math.pi)
    got, _ = model_freqs(QC2, {"b2": 0.0})
    assert np.allclose(got, ref, rtol=1e-10)


def test_nominal_values_are_the_papers():
    assert SEAT3.nominal == {"mp": 78.0, "ms": 325.0, "mu": 45.0, "b1": 850.0, "b2": 1550.0,
                             "k1": 8550.0, "k2": 24000.0, "kt": 190000.0, "bt": 0.0}
    assert SEAT3.static_wheel_load(SEAT3.nominal) == pytest.approx(448 * 9.80665)


@pytest.mark.parametrize("name", ["mp", "ms", "mu", "kt"])
@pytest.mark.parametrize("value", [0.0, -1.0])
def test_masses_and_tyre_stiffness_must_be_positive(name, value):
    with pytest.raises(ParameterError, match=rf"\b{name}\b"):
        SEAT3.params({name: value})


@pytest.mark.parametrize("name", ["b1", "b2", "bt", "k1", "k2"])
def test_stiffness_and_damping_must_be_non_negative(name):
    SEAT3.params({name: 0.0})  # zero is allowed
    with pytest.raises(ParameterError, match=rf"\b{name}\b"):
        SEAT3.params({name: -0.5})


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf, "abc"])
def test_values_must_be_finite_numbers(value):
    with pytest.raises(ParameterError, match=r"\bk2\b"):
        SEAT3.params({"k2": value})


def test_array_parameters_are_validated_elementwise_and_unknown_names_rejected():
    with pytest.raises(ParameterError, match=r"\bb2\b"):
        SEAT3.params({"b2": np.array([1000.0, -1.0, 2000.0])})
    with pytest.raises(ParameterError, match="k1"):
        QC2.params({"k1": 1000.0})  # the 2-DOF car has no seat spring
    with pytest.raises(ValueError, match="seat9"):
        get_model("seat9")
