"""Closed-form random-road variances of the 2-DOF quarter car (bt = 0).

With road velocity white of two-sided intensity q (m^2/s, per Hz on
-inf..inf), an output with transfer function H(s) from road velocity has
variance q * I, I = (1/2 pi) int_-inf^inf |H(j w)|^2 dw. For a 4th-order
denominator I is the standard table integral I4 (written out below); its
normalisation is checked here on toys with known integrals and against
numerical quadrature. The transfer functions are derived by hand from
M x2'' = -c(x2'-x3') - k(x2-x3),  m x3'' = c(x2'-x3') + k(x2-x3) - kt(x3-xr).
"""
import math

import numpy as np
import pytest
from qcar.models import QC2, stationary_rms
from qcar.models.stationary import velocity_intensity
from scipy.integrate import quad


def i4(b, a):
    """(1/2pi) int |B(jw)/A(jw)|^2 dw, B = b3 s^3+..+b0, A = a4 s^4+..+a0 (coefficients high first)."""
    b3, b2, b1, b0 = b
    a4, a3, a2, a1, a0 = a
    num = (b3 ** 2 * (-a0 ** 2 * a3 + a0 * a1 * a2) + (b2 ** 2 - 2 * b1 * b3) * a0 * a1 * a4
           + (b1 ** 2 - 2 * b0 * b2) * a0 * a3 * a4 + b0 ** 2 * (-a1 * a4 ** 2 + a2 * a3 * a4))
    den = 2 * a0 * a4 * (-a0 * a3 ** 2 - a1 ** 2 * a4 + a1 * a2 * a3)
    return num / den


def numeric(b, a):
    def integrand(w):
        s = 1j * w
        return abs(np.polyval(b, s) / np.polyval(a, s)) ** 2
    pts = [0, 1, 10, 30, 60, 100, 300, 1000, 1e4]
    total = sum(quad(integrand, lo, hi, limit=400, epsabs=0, epsrel=1e-12)[0]
                for lo, hi in zip(pts[:-1], pts[1:]))
    total += quad(integrand, pts[-1], np.inf, limit=400)[0]
    return 2 * total / (2 * math.pi)  # even integrand


@pytest.mark.parametrize("b,expected", [((0, 0, 0, 1), 5 / 32), ((0, 0, 1, 0), 1 / 32),
                                        ((0, 1, 0, 0), 1 / 32), ((1, 0, 0, 0), 5 / 32)])
def test_i4_normalisation_on_known_integrals(b, expected):
    # A = (s+1)^4: (1/2pi) int w^(2j)/(1+w^2)^4 dw = B(j+1/2, 7/2-j)/(2 pi) = 5/32, 1/32, 1/32, 5/32
    assert i4(b, (1, 4, 6, 4, 1)) == pytest.approx(expected, rel=1e-12)


def transfer_functions(p):
    M, m, c, k, kt = p["ms"], p["mu"], p["b2"], p["k2"], p["kt"]
    delta = (M * m, (M + m) * c, (M + m) * k + M * kt, c * kt, k * kt)
    return delta, {
        "body_acc_rms": (0, kt * c, kt * k, 0),
        "susp_defl_rms": (0, 0, -kt * M, 0),
        "tire_defl_rms": (-M * m, -(M + m) * c, -(M + m) * k, 0),
    }


PARAMS = [
    {},
    {"b2": 800.0, "k2": 15000.0},
    {"ms": 250.0, "mu": 35.0, "b2": 3000.0, "k2": 40000.0, "kt": 250000.0},
    {"b2": 400.0, "kt": 120000.0},
]


def test_i4_agrees_with_quadrature_for_the_quarter_car():
    delta, tfs = transfer_functions({**QC2.nominal})
    for name, b in tfs.items():
        assert i4(b, delta) == pytest.approx(numeric(b, delta), rel=1e-7), name


@pytest.mark.parametrize("over", PARAMS)
@pytest.mark.parametrize("road_class,kmh", [("C", 40.0), ("B", 90.0)])
def test_lyapunov_equals_closed_form(over, road_class, kmh):
    p = {**QC2.nominal, **over}
    v = kmh / 3.6
    # q from the ISO 8608 definition, not from the module: 1/2 of 4 pi^2 n0^2 Gd(n0) V
    gd0 = {"B": 64e-6, "C": 256e-6}[road_class]
    q = 0.5 * 4 * math.pi ** 2 * 0.1 ** 2 * gd0 * v
    assert velocity_intensity(road_class, v) == pytest.approx(q, rel=1e-14)
    delta, tfs = transfer_functions(p)
    st = stationary_rms(QC2, over, road_class, v)
    for name, b in tfs.items():
        assert float(st[name][0]) == pytest.approx(math.sqrt(q * i4(b, delta)), rel=1e-6), name
    # tyre load = kt x tyre deflection; the 2-DOF seat is the body
    assert float(st["tire_load_rms"][0]) == pytest.approx(
        p["kt"] * math.sqrt(q * i4(tfs["tire_defl_rms"], delta)), rel=1e-6)
    assert float(st["seat_acc_rms"][0]) == pytest.approx(float(st["body_acc_rms"][0]), rel=1e-12)


def test_batched_lyapunov_equals_closed_form():
    b2 = np.array([500.0, 1550.0, 2500.0])
    st = stationary_rms(QC2, {"b2": b2}, "C", 40 / 3.6)
    q = 0.5 * 4 * math.pi ** 2 * 0.01 * 256e-6 * 40 / 3.6
    for i, c in enumerate(b2):
        delta, tfs = transfer_functions({**QC2.nominal, "b2": c})
        assert st["susp_defl_rms"][i] == pytest.approx(math.sqrt(q * i4(tfs["susp_defl_rms"], delta)),
                                                       rel=1e-6)
