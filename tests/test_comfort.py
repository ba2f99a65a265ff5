"""ISO 2631-1 comfort measures on signals whose values are known by hand."""
import math

import numpy as np
import pytest
from qcar.models import comfort

DT = 0.001


def grid(duration):
    return np.arange(0.0, duration + DT / 2, DT)


def test_rms_of_a_sine_is_amplitude_over_root_two():
    t = grid(10.0)
    for amp, f in ((0.7, 1.0), (2.0, 7.5), (0.05, 33.0)):
        y = amp * np.sin(2 * math.pi * f * t)
        assert float(comfort.rms(y, DT)) == pytest.approx(amp / math.sqrt(2), rel=1e-6)


def test_rms_is_over_the_record_and_batched():
    t = grid(4.0)
    y = np.stack([np.full(t.size, 0.3), np.where(t < 2.0, 1.0, 0.0)])
    # a constant, and a half-on record: sqrt(1 * 2 s / 4 s), up to one trapezoid edge
    assert np.allclose(comfort.rms(y, DT), [0.3, math.sqrt(0.5)], rtol=1e-3)


def test_vdv_of_a_constant():
    for c, duration in ((0.5, 8.0), (1.2, 60.0)):
        y = np.full(grid(duration).size, c)
        assert float(comfort.vdv(y, DT)) == pytest.approx(c * duration ** 0.25, rel=1e-9)


def test_vdv_of_a_sine():
    # int (A sin)^4 dt over whole periods = 3/8 A^4 T
    t = grid(20.0)
    a = 0.8
    y = a * np.sin(2 * math.pi * 3.0 * t)
    assert float(comfort.vdv(y, DT)) == pytest.approx((3 / 8 * a ** 4 * 20.0) ** 0.25, rel=1e-6)


def test_mtvv_of_a_burst():
    t = grid(10.0)
    long_burst = np.where((t >= 3.0) & (t < 5.0), 1.5, 0.0)  # 2 s at 1.5 m/s^2
    short_burst = np.where((t >= 3.0) & (t < 3.25), 2.0, 0.0)  # 0.25 s at 2 m/s^2
    assert float(comfort.mtvv(long_burst, DT)) == pytest.approx(1.5, rel=1e-3)
    # a 1 s window that holds all of a 0.25 s burst: sqrt(2^2 * 0.25 / 1)
    assert float(comfort.mtvv(short_burst, DT)) == pytest.approx(1.0, rel=2e-3)
    # the whole-record r.m.s. of the short burst is far lower: MTVV sees the transient
    assert float(comfort.rms(short_burst, DT)) < 0.35
    # shorter than the window: undefined
    assert math.isnan(float(comfort.mtvv(np.ones(500), DT)))


def test_crest_factor():
    t = grid(10.0)
    assert float(comfort.crest_factor(np.sin(2 * math.pi * 2.0 * t), DT)) == pytest.approx(
        math.sqrt(2), rel=1e-5)
    square = np.sign(np.sin(2 * math.pi * 2.0 * t + 0.1))
    assert float(comfort.crest_factor(square, DT)) == pytest.approx(1.0, rel=1e-3)
    spikes = np.zeros(t.size)
    spikes[::1000] = 1.0  # one sample per second: peak 1, rms sqrt(dt)
    assert float(comfort.crest_factor(spikes, DT)) == pytest.approx(1 / math.sqrt(DT), rel=0.05)


# ISO 2631-1 Annex C bands overlap; the documented rule splits each overlap at its geometric mean:
# 0.315 | sqrt(0.5*0.63)=0.5612 | sqrt(0.8*1.0)=0.8944 | sqrt(1.25*1.6)=1.4142 | sqrt(2*2.5)=2.2361
@pytest.mark.parametrize("a_w,label", [
    (0.0, "not uncomfortable"), (0.314, "not uncomfortable"),
    (0.316, "a little uncomfortable"), (0.45, "a little uncomfortable"), (0.560, "a little uncomfortable"),
    (0.562, "fairly uncomfortable"), (0.7, "fairly uncomfortable"), (0.894, "fairly uncomfortable"),
    (0.895, "uncomfortable"), (1.2, "uncomfortable"), (1.414, "uncomfortable"),
    (1.415, "very uncomfortable"), (1.8, "very uncomfortable"), (2.236, "very uncomfortable"),
    (2.237, "extremely uncomfortable"), (10.0, "extremely uncomfortable"),
])
def test_annex_c_label_boundaries(a_w, label):
    assert comfort.comfort_label(a_w) == label


def test_summary_notes_invalid_rms_method_above_crest_nine():
    t = grid(20.0)
    rng = np.random.default_rng(0)
    calm = 0.05 * rng.standard_normal(t.size)
    shock = calm.copy()
    shock[10000] = 5.0  # one jolt: peak / rms well above 9
    s_calm, s_shock = comfort.summary(calm, DT), comfort.summary(shock, DT)
    assert s_calm["crest_factor"] < 9 and "note" not in s_calm
    assert s_shock["crest_factor"] > 9
    assert "VDV" in s_shock["note"] and "not valid" in s_shock["note"]
    # a VDV is still given, and is dominated by the jolt
    assert s_shock["vdv"] > 2 * s_calm["vdv"]
    for key in ("wrms", "vdv", "mtvv", "crest_factor", "comfort"):
        assert key in s_calm


def test_mtvv_and_crest_of_an_abrupt_sine_skip_the_filter_start_up():
    """A 1 Hz sine that starts abruptly at t = 0: its steady running r.m.s. is |Wk(1 Hz)|/sqrt(2)
    (ISO 2631-1 Table 3: 0.482) and its crest factor sqrt(2). Read from t = 0, the weighting
    filter's start-up inflates the MTVV by about 6%; read after its settling time, within 0.2%."""
    from qcar.models import weighting

    dt = 0.001
    t = np.arange(0.0, 10.0 + dt / 2, dt)
    aw = weighting.apply(np.sin(2 * math.pi * t), dt, "wk")
    steady = 0.482 / math.sqrt(2)
    assert float(comfort.mtvv(aw, dt)) / steady - 1 > 0.05  # the start-up case itself
    settle = weighting.settling_time("wk")
    s = comfort.summary(aw, dt, settle)
    assert s["mtvv"] == pytest.approx(steady, rel=0.002)
    assert s["crest_factor"] == pytest.approx(math.sqrt(2), rel=0.005)


def test_mtvv_needs_a_window_after_the_start_up():
    s = comfort.summary(np.ones(3000), DT, settle_s=2.6)
    assert s["mtvv"] is None and "MTVV needs" in s["mtvv_note"]
