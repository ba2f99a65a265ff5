"""ISO 2631-1 frequency weightings against the standard's own numbers.

References: ISO 2631-1:1997 Table 3 (weighting factors x 1000 at the one-third
octave band centres) and the Annex A transfer functions, written here from the
standard's formulas independently of models.weighting.
"""
import math
import warnings

import numpy as np
import pytest
from qcar.models import weighting
from scipy import signal

# ISO 2631-1:1997 Table 3, weighting factor x 1000 at nominal band centres (Hz).
TABLE3_WK = {
    0.5: 418, 0.63: 459, 0.8: 477, 1: 482, 1.25: 484, 1.6: 494, 2: 531, 2.5: 631,
    3.15: 804, 4: 967, 5: 1039, 6.3: 1054, 8: 1036, 10: 988, 12.5: 902, 16: 768,
    20: 636, 25: 513, 31.5: 405, 40: 314, 50: 246, 63: 186, 80: 132,
}
TABLE3_WD = {
    0.5: 853, 0.8: 992, 1: 1011, 1.25: 1008, 1.6: 968, 2: 890, 2.5: 776, 3.15: 642,
    4: 512, 5: 409, 6.3: 323, 8: 253, 16: 125, 31.5: 63.2, 63: 29.5,
}


@pytest.mark.parametrize("name,table", [("wk", TABLE3_WK), ("wd", TABLE3_WD)])
def test_magnitude_matches_iso2631_table3(name, table):
    f = np.array(list(table), dtype=float)
    ref = np.array(list(table.values()), dtype=float) / 1000.0
    rel = np.abs(weighting.magnitude(f, name) / ref - 1.0)
    worst = int(np.argmax(rel))
    assert rel.max() < 0.005, f"{name} at {f[worst]} Hz off by {100 * rel[worst]:.3f} %"


def iso_annex_a(f, name):
    """Complex H(j 2 pi f) written directly from ISO 2631-1 Annex A."""
    s = 2j * math.pi * np.asarray(f, dtype=float)
    w = {k: 2 * math.pi * v for k, v in
         {"f1": 0.4, "f2": 100.0, "f3": 12.5, "f4": 12.5, "f5": 2.37, "f6": 3.35}.items()}
    if name == "wd":
        w["f3"] = w["f4"] = 2 * math.pi * 2.0
    q1 = q2 = 1 / math.sqrt(2)
    q4, q5, q6 = 0.63, 0.91, 0.91
    hh = 1 / (1 + w["f1"] / (q1 * s) + (w["f1"] / s) ** 2)
    hl = 1 / (1 + s / (q2 * w["f2"]) + (s / w["f2"]) ** 2)
    ht = (1 + s / w["f3"]) / (1 + s / (q4 * w["f4"]) + (s / w["f4"]) ** 2)
    h = hh * hl * ht
    if name == "wk":
        h = h * ((1 + s / (q5 * w["f5"]) + (s / w["f5"]) ** 2)
                 / (1 + s / (q6 * w["f6"]) + (s / w["f6"]) ** 2) * (w["f5"] / w["f6"]) ** 2)
    return h


@pytest.mark.parametrize("name", ["wk", "wd"])
def test_statespace_cascade_has_the_annex_a_response(name):
    a, b, c, d = weighting.statespace(name)
    f = np.logspace(-1.5, 2.5, 200)
    s = 2j * math.pi * f
    eye = np.eye(a.shape[0])
    h_ss = np.array([c @ np.linalg.solve(si * eye - a, b) + d for si in s])
    ref = iso_annex_a(f, name)
    assert np.max(np.abs(h_ss - ref) / np.abs(ref)) < 1e-9
    assert np.allclose(weighting.magnitude(f, name), np.abs(ref), rtol=1e-10, atol=0)


@pytest.mark.parametrize("name", ["wk", "wd"])
def test_statespace_is_well_scaled(name):
    a, _, _, _ = weighting.statespace(name)
    assert np.abs(a).max() < 1e3
    # for contrast, the companion form of the same (multiplied-out) transfer function:
    # about 7e12 for Wk (8th order) and 4e8 for Wd (6th order)
    a_, b_, c_, d_ = weighting.statespace(name)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", signal.BadCoefficients)
        num, den = signal.ss2tf(a_, b_[:, None], c_[None, :], np.atleast_2d(d_))
        comp = signal.tf2ss(num[0], den)[0]
    assert np.abs(comp).max() > {"wk": 1e12, "wd": 1e8}[name]


@pytest.mark.parametrize("name,f", [("wk", 1.0), ("wk", 5.0), ("wk", 20.0), ("wd", 2.0)])
def test_discrete_filter_steady_state_gain(name, f):
    dt = 0.001
    t = np.arange(0.0, 30.0 + dt / 2, dt)
    y = weighting.apply(np.sin(2 * math.pi * f * t), dt, name)
    # least-squares amplitude over the last 10 s (an integer number of periods)
    keep = t >= 20.0
    basis = np.column_stack([np.sin(2 * math.pi * f * t[keep]), np.cos(2 * math.pi * f * t[keep])])
    coef, *_ = np.linalg.lstsq(basis, y[keep], rcond=None)
    amp = math.hypot(*coef)
    ref = abs(iso_annex_a(f, name))
    assert amp == pytest.approx(ref, rel=0.005)


def test_unknown_weighting_is_rejected():
    with pytest.raises(ValueError, match="wx"):
        weighting.magnitude(1.0, "wx")


def _sine_gain(f, fs, name, seconds=12.0):
    """Steady amplitude of the weighted unit sine at f (Hz), sampled at fs (Hz).

    Least squares over the last 4 s (an integer number of periods is not
    needed: sine and cosine are both fitted)."""
    dt = 1.0 / fs
    t = np.arange(0.0, seconds, dt)
    y = weighting.apply(np.sin(2 * math.pi * f * t), dt, name)
    keep = t >= seconds - 4.0
    basis = np.column_stack([np.sin(2 * math.pi * f * t[keep]), np.cos(2 * math.pi * f * t[keep])])
    coef, *_ = np.linalg.lstsq(basis, y[keep], rcond=None)
    return math.hypot(*coef)


@pytest.mark.parametrize("name,table", [("wk", TABLE3_WK), ("wd", TABLE3_WD)])
def test_sampled_weighting_conforms_to_table3_at_every_sample_rate(name, table):
    """Sines at every Table 3 band centre at 200, 500, 1000 and 5000 Hz within +-1%.

    The reference is the standard's tabulated factor, not the code's analog
    response; the failure message prints the whole deviation table."""
    rates = (200, 500, 1000, 5000)
    dev = {(f, fs): _sine_gain(f, fs, name) / (w / 1000.0) - 1.0
           for f, w in table.items() for fs in rates}
    worst = max(abs(v) for v in dev.values())
    lines = [f"{name} deviation from ISO 2631-1 Table 3 (%)",
             "band Hz  " + "".join(f"{fs:>9d}" for fs in rates)]
    lines += [f"{f:>7g}  " + "".join(f"{100 * dev[f, fs]:>9.3f}" for fs in rates) for f in table]
    assert worst < 0.01, "\n".join(lines)


@pytest.mark.parametrize("fs", [200, 333, 1000])
def test_sampled_weighting_matches_annex_a_between_the_band_centres(fs):
    """A multisine of 60 log-spaced frequencies 0.5-89 Hz with random phases: every component
    of the weighted record has the Annex A gain within 1% (an independent evaluation), so
    every one-third-octave band 0.5-80 Hz holds, not only its centre. The frequencies are
    multiples of 0.05 Hz, so the last 20 s hold whole periods and one DFT separates them."""
    dt = 1.0 / fs
    f = np.unique(np.round(np.logspace(np.log10(0.5), np.log10(89.0), 60) * 20)) / 20
    t = np.arange(int(30 * fs)) * dt
    phase = np.random.default_rng(7).uniform(0, 2 * math.pi, f.size)
    x = np.sin(2 * math.pi * f[:, None] * t + phase[:, None]).sum(axis=0)
    y = weighting.apply(x, dt, "wk")
    n = int(20 * fs)
    amp = 2 * np.abs(np.fft.rfft(y[-n:]))[np.round(f * 20).astype(int)] / n
    rel = amp / np.abs(iso_annex_a(f, "wk")) - 1
    worst = int(np.argmax(np.abs(rel)))
    assert np.abs(rel).max() < 0.01, f"at {fs} Hz: {f[worst]} Hz off by {100 * rel[worst]:.3f} %"


def test_weighting_starts_at_rest():
    """Nothing comes out before the input starts (causal start from rest, no wrap-round)."""
    dt = 0.002
    x = np.zeros(5000)
    x[2500:] = np.sin(2 * math.pi * 3.0 * dt * np.arange(2500))
    y = weighting.apply(x, dt, "wk")
    assert np.abs(y[:2400]).max() < 1e-6 * np.abs(y).max()


def test_nyquist_note_only_below_the_band():
    assert weighting.nyquist_note(1 / 200) is None
    assert weighting.nyquist_note(1 / 180) is None
    note = weighting.nyquist_note(0.1)
    assert note and "Nyquist" in note and "5 Hz" in note


def test_settling_time_is_the_high_pass_decay():
    """0.4 Hz Butterworth high-pass: poles at w1 (-1 +- j)/sqrt(2), envelope exp(-w1 t / sqrt(2))."""
    rate = 2 * math.pi * 0.4 / math.sqrt(2)
    assert weighting.settling_time("wk") == pytest.approx(math.log(100) / rate, rel=1e-9)


def test_a_huge_record_is_weighted_like_an_ordinary_one():
    """The weighting is linear: a 1e306 m/s^2 sine is the unit sine's output times 1e306. Its FFT
    sums would overflow (NaN); weighted divided by its peak, it does not."""
    dt = 0.001
    t = np.arange(0.0, 6.0, dt)
    x = np.sin(2 * math.pi * 4.0 * t)
    ref = weighting.apply(x, dt, "wk")
    got = weighting.apply(x * 1e306, dt, "wk")
    assert np.all(np.isfinite(got))
    assert np.abs(got / 1e306 - ref).max() < 1e-12 * np.abs(ref).max()


def test_fft_length_counts_the_zero_padding():
    """The padding lets the slowest pole's envelope exp(-w1 t / sqrt(2)) (0.4 Hz Butterworth
    high-pass) fall to 1e-6: ln(1e6) sqrt(2) / (2 pi 0.4) = 7.77 s, whatever the record's length."""
    pad_s = math.log(1e6) * math.sqrt(2) / (2 * math.pi * 0.4)
    assert weighting.pad_seconds("wk") == pytest.approx(pad_s, rel=1e-12)
    assert weighting.fft_length(3, 1e-9, "wk") >= 3 + pad_s / 1e-9  # 7.8e9 samples: refused upstream
    n = weighting.fft_length(4001, 0.001, "wk")
    assert 4001 + pad_s / 0.001 <= n <= 1.25 * (4001 + pad_s / 0.001)
    assert weighting.fft_length(4001, 0.001, "wk", history_s=5.0) < n  # a discarded lead-in pads less
