"""Lyapunov stationary r.m.s. against a long time-domain run.

The road is the harmonic sum of models.road with a wide band
(0.001-20 cycles/m, dn = 0.0005). Over exactly one period of that sum
(1/dn = 2000 m, 180 s at 40 km/h) the r.m.s. of a linear response is the
deterministic sum over harmonics: there is no statistical (seed) error, so
the simulated r.m.s. must equal the Lyapunov value up to the band limits and
the frequency spacing. The Lyapunov side has no band limit; for the tyre
deflection the missing tail above the band is known in closed form
(H -> -1/s for road velocity in, so it is q / (pi w_max)) and is removed.
"""
import math

import numpy as np
import pytest
from qcar.models import SEAT3, Scenario, comfort, simulate, stationary_rms
from qcar.models.stationary import velocity_intensity

V = 40 / 3.6
WIDE = "iso8608:C,nmin=0.001,nmax=20,dn=0.0005"
PERIOD_S = 1 / 0.0005 / V  # 180 s


@pytest.fixture(scope="module")
def long_run():
    designs = {"b2": np.array([1550.0, 800.0]), "k1": np.array([8550.0, 5000.0]),
               "b1": np.array([850.0, 1200.0])}
    sc = Scenario(road=WIDE, speed_kmh=40.0, duration_s=round(PERIOD_S, 6), dt=0.0005,
                  lead_in_s=20.0, seed=1)
    sim = simulate(SEAT3, designs, sc,
                   outputs=("seat_acc", "seat_defl", "susp_defl", "tire_defl", "tire_force"))
    return designs, sc, sim, stationary_rms(SEAT3, designs, "C", V)


@pytest.mark.parametrize("key,signal", [("seat_wrms", "seat_wacc"), ("seat_acc_rms", "seat_acc"),
                                        ("susp_defl_rms", "susp_defl"),
                                        ("seat_defl_rms", "seat_defl")])
def test_lyapunov_equals_long_run(long_run, key, signal):
    _, sc, sim, st = long_run
    got = comfort.rms(sim.signals[signal], sc.dt)
    assert np.all(st[key] > 0)
    assert np.allclose(got, st[key], rtol=0.002), (got, st[key])


def test_tyre_load_equals_long_run_after_band_limit_tail(long_run):
    designs, sc, sim, st = long_run
    q = velocity_intensity("C", V)
    w_max = 2 * math.pi * 20.0 * V  # rad/s, the road's upper band limit at speed
    tail = q / (math.pi * w_max)  # variance of tyre deflection above the band
    defl = np.sqrt(st["tire_defl_rms"] ** 2 - tail)
    load = np.sqrt(st["tire_load_rms"] ** 2 - tail * 190000.0 ** 2)
    assert np.allclose(comfort.rms(sim.signals["tire_defl"], sc.dt), defl, rtol=0.002)
    assert np.allclose(comfort.rms(sim.signals["tire_force"], sc.dt), load, rtol=0.002)
    # without the tail correction the band-limited run is visibly lower (about 0.6 %)
    assert np.all(comfort.rms(sim.signals["tire_force"], sc.dt) < 0.997 * st["tire_load_rms"])


def test_issue_figure_seat_acceleration_class_c_40kmh():
    st = stationary_rms(SEAT3, None, "C", V)
    assert float(st["seat_acc_rms"][0]) == pytest.approx(0.69, abs=0.005)


def test_rms_scales_with_sqrt_of_class_and_speed():
    # Gd quadruples per class and q is proportional to V: r.m.s. ~ 2^class * sqrt(V) for
    # the non-weighted outputs (linear system driven by white noise)
    c = stationary_rms(SEAT3, None, "C", V)
    d = stationary_rms(SEAT3, None, "D", 4 * V)
    for k in ("seat_acc_rms", "susp_defl_rms", "seat_wrms", "tire_load_rms"):
        assert float(d[k][0]) == pytest.approx(4.0 * float(c[k][0]), rel=1e-9)


def test_tyre_damping_makes_tyre_load_variance_unbounded():
    st = stationary_rms(SEAT3, {"bt": 100.0}, "C", V)
    assert math.isinf(float(st["tire_load_rms"][0]))
    assert math.isfinite(float(st["seat_wrms"][0]))
