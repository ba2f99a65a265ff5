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


def pulse_record(at_s, duration=10.0, peak=20.0, width=0.05):
    """A 20 m/s^2 half-sine shock of 50 ms starting at ``at_s`` (s) in an otherwise quiet record."""
    t = grid(duration)
    a = np.where((t >= at_s) & (t < at_s + width), peak * np.sin(math.pi * (t - at_s) / width), 0.0)
    return t, a


def test_an_early_shock_counts_as_much_as_a_late_one():
    """The same shock at 1 s (inside the weighting's 2.6 s settling time) and at 6 s: the MTVV and
    the crest factor are read from t = 0, so they agree (qcar skipped the first 2.6 s and gave the
    early shock a 100 times lower MTVV). The record is quiet before the shock, so the filter's
    start does not matter: no start-up warning."""
    from qcar.models import weighting

    res = []
    for at in (1.0, 6.0):
        _, a = pulse_record(at)
        summ, start = comfort.assess(a, DT, "wk")
        assert start == []
        res.append(summ)
        # the 1 s window holding the whole weighted shock: its r.m.s. bounds the MTVV from below
        aw = weighting.apply(a, DT, "wk")
        k = int(round(at / DT))
        window = aw[k:k + 1001]
        assert summ["mtvv"] >= math.sqrt(np.sum(window[:-1] ** 2) * DT / 1.0) * (1 - 1e-9)
    early, late = res
    assert early["mtvv"] == pytest.approx(late["mtvv"], rel=0.01)
    assert early["crest_factor"] == pytest.approx(late["crest_factor"], rel=0.01)
    assert early["crest_factor"] > 9 and "VDV" in early["note"]


def wk_step_response(t):
    """Step response of Wk written from ISO 2631-1 Annex A (scipy.signal), independent of qcar."""
    from scipy import signal

    w = {k: 2 * math.pi * v for k, v in {"f1": 0.4, "f2": 100.0, "f3": 12.5, "f4": 12.5,
                                         "f5": 2.37, "f6": 3.35}.items()}
    q = 1 / math.sqrt(2)
    num = np.polymul([1.0, 0.0, 0.0], [w["f2"] ** 2])  # high-pass s^2 and low-pass w2^2 numerators
    den = np.polymul([1.0, w["f1"] / q, w["f1"] ** 2], [1.0, w["f2"] / q, w["f2"] ** 2])
    # Ht = (1 + s/w3) / (1 + s/(Q4 w4) + s^2/w4^2), Hs = (w5/w6)^2 (1 + s/(Q5 w5) + s^2/w5^2) / (...)
    num = np.polymul(num, [w["f4"] ** 2 / w["f3"], w["f4"] ** 2])
    den = np.polymul(den, [1.0, w["f4"] / 0.63, w["f4"] ** 2])
    num = np.polymul(num, [1.0, w["f5"] / 0.91, w["f5"] ** 2])
    den = np.polymul(den, [1.0, w["f6"] / 0.91, w["f6"] ** 2])
    _, y = signal.step((num, den), T=t)
    return y


def test_an_offset_at_the_start_is_a_start_up_warning_of_its_size():
    """A record of 9.81 m/s^2 (gravity left in). Started at rest, Wk rings: a_w is 9.81 times the
    r.m.s. of Wk's step response, computed here with scipy from Annex A. Started in the steady
    state of the first sample, the filter puts out nothing. Each figure that moves is a
    weighting_start_up warning whose value is the difference, in the figure's unit."""
    t = grid(6.0)
    a = np.full(t.size, 9.81)
    summ, start = comfort.assess(a, DT, "wk")
    step = 9.81 * wk_step_response(t)
    ref_wrms = math.sqrt(np.trapezoid(step ** 2, t) / t[-1])
    # the sampled step against the analog one: they differ only near 500 Hz, where Wk is ~1e-3
    assert summ["wrms"] == pytest.approx(ref_wrms, rel=1e-3)
    by_figure = {f.message.split(" depends")[0]: f for f in start}
    assert {f.code for f in start} == {"weighting_start_up"}
    assert set(by_figure) >= {"the a_w", "the VDV", "the MTVV"}
    # the other start gives 0: the difference is the whole figure, the limit 1% of it
    assert by_figure["the a_w"].value == pytest.approx(summ["wrms"], rel=1e-9)
    assert by_figure["the a_w"].limit == pytest.approx(0.01 * summ["wrms"], rel=1e-9)
    assert by_figure["the MTVV"].value == pytest.approx(summ["mtvv"], rel=1e-9)
    assert "m/s^2" in by_figure["the a_w"].message and "9.81" in by_figure["the a_w"].message


def test_a_record_that_starts_at_zero_has_no_start_up_warning():
    t = grid(6.0)
    assert comfort.start_up(0.5 * np.sin(2 * math.pi * 4.0 * t), DT, "wk") == []


@pytest.mark.parametrize("size", [1e-320, 1e-200, 1e200])
def test_tiny_and_huge_records_give_finite_correct_figures(size):
    """A +-size square wave: its r.m.s. is ``size`` exactly, whatever the size (squares of 1e-320
    underflow to 0, of 1e200 overflow to inf). Weighted figures equal those of the same record at
    unit size times ``size``; a subnormal figure is good to its spacing, 4.9e-324."""
    t = grid(5.0)
    unit = np.where(np.sin(2 * math.pi * 2.0 * t + 0.1) >= 0, 1.0, -1.0)
    rec = unit * size
    assert float(comfort.rms(rec, DT)) == pytest.approx(abs(rec[0]), rel=1e-12)
    assert float(comfort.vdv(rec, DT)) == pytest.approx(abs(rec[0]) * 5.0 ** 0.25, rel=1e-12)
    tiny, _ = comfort.assess(rec, DT, "wk")
    ref, _ = comfort.assess(unit, DT, "wk")
    scale = abs(rec[0])
    for key in ("wrms", "vdv", "mtvv"):
        assert math.isfinite(tiny[key]) and tiny[key] > 0
        assert tiny[key] == pytest.approx(ref[key] * scale, rel=1e-9, abs=2 * 4.95e-324)
    assert tiny["crest_factor"] == pytest.approx(ref["crest_factor"], rel=1e-9)
    assert tiny["comfort"] == comfort.comfort_label(ref["wrms"] * scale)


def test_mtvv_needs_a_one_second_window():
    s = comfort.summary(np.ones(900), DT)
    assert s["mtvv"] is None and "MTVV needs 1 s" in s["mtvv_note"]
    assert comfort.summary(np.ones(1100), DT)["mtvv"] == pytest.approx(1.0, rel=1e-12)
