"""ISO 2631-1 frequency weightings Wk (vertical) and Wd (horizontal).

Each weighting is the product of second-order sections (ISO 2631-1:1997,
Annex A): band limiting (high-pass f1 = 0.4 Hz, low-pass f2 = 100 Hz,
Butterworth Q = 1/sqrt(2)), the acceleration-velocity transition ``Ht`` and,
for Wk, the upward step ``Hs``.

Two realisations of the one definition:

* **Continuous** (:func:`statespace`): the sections kept apart with scaled
  states ``[w0^2 x, w0 x']``, so every state-matrix entry is of the order of
  the section's own angular frequency (at most 2 pi 100 rad/s). Multiplying
  them into one 8th-order companion form gives entries near 1e12 and is
  useless for time stepping and in an NLP. The collocation NLP and the
  Lyapunov statistics integrate these states.
* **Sampled records** (:func:`apply`): frequency-domain weighting of the whole
  record, ``irfft(W(j 2 pi f_k) rfft(a))`` on a zero-padded grid.

Why the frequency domain for sampled records. A time-domain discretisation of
an analog filter cannot hold the analog magnitude up to 0.8 of the Nyquist
frequency, which is where the 80 Hz band sits at 200 Hz: the first-order hold
of the whole cascade loses ``sinc^2(f dt)`` (-43% at 80 Hz and 200 Hz, -2.1%
at 1 kHz), the old hold per section compounded that to ``sinc^4``, and a
bilinear transform, prewarped or not, maps 80 Hz at 200 Hz onto the analog
response at 196 Hz. Multiplying the record's spectrum by the analog ``W``
(complex, so the phase is the analog filter's too) is exact at every
frequency below Nyquist, at every sample rate, and the qcar use is whole
records, never a stream. Zero padding makes the circular convolution the
linear one: the filter starts at rest before the first sample, as an
instrument switched on at the first sample would, and nothing of the end of
the record wraps round onto its start. The cost is one rfft/irfft pair per
record (numpy only), about that of the 4-section ``sosfilt`` it replaces.

Above the Nyquist frequency nothing can be weighted: :func:`nyquist_note`
says so when the 80 Hz band is not resolved (fs < 2 x 89.8 Hz).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache, lru_cache

import numpy as np

Q_BUTTER = 1.0 / math.sqrt(2.0)

#: Upper edge of the 80 Hz one-third-octave band (80 x 10^(1/20) = 89.8 Hz), the top of
#: the band ISO 2631-1 Table 3 tabulates; a record must resolve it.
BAND_TOP_HZ = 80.0 * 10.0 ** (1.0 / 20.0)

#: The zero padding lets the impulse response decay to this fraction of its
#: envelope before it could wrap round onto the record's start.
PAD_DECAY = 1e-6

#: Records whose peak lies outside this range are weighted divided by their peak (their FFT
#: would under- or overflow); inside it nothing is rescaled, so results are bit for bit the same.
SAFE_PEAK = (1e-150, 1e150)


@dataclass(frozen=True)
class Section:
    """``H(s) = (b2 s^2 + b1 s + b0) / (s^2 + a1 s + a0)`` with ``a0 = w0^2``."""

    num: tuple[float, float, float]  # (b2, b1, b0)
    w0: float
    q: float

    @property
    def den(self) -> tuple[float, float, float]:
        """Denominator coefficients ``(1, a1, a0)``."""
        return (1.0, self.w0 / self.q, self.w0 ** 2)

    def response(self, s: np.ndarray) -> np.ndarray:
        """Complex response at Laplace variable ``s`` (rad/s)."""
        b2, b1, b0 = self.num
        a2, a1, a0 = self.den
        return (b2 * s ** 2 + b1 * s + b0) / (a2 * s ** 2 + a1 * s + a0)

    def statespace(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        """Scaled controllable realisation ``(A, B, C, D)``.

        States are ``w0^2 x`` and ``w0 x'`` of ``x'' + a1 x' + a0 x = u``.
        """
        b2, b1, b0 = self.num
        _, a1, a0 = self.den
        w = self.w0
        a = np.array([[0.0, w], [-w, -a1]])
        b = np.array([0.0, w])
        c = np.array([(b0 - b2 * a0) / w ** 2, (b1 - b2 * a1) / w])
        return a, b, c, b2


def _w(f: float) -> float:
    return 2.0 * math.pi * f


def _transition(f3: float, f4: float, q4: float) -> Section:
    w3, w4 = _w(f3), _w(f4)
    # (1 + s/w3) / (1 + s/(Q4 w4) + s^2/w4^2), multiplied through by w4^2
    return Section((0.0, w4 ** 2 / w3, w4 ** 2), w4, q4)


def _band_limits() -> list[Section]:
    w1, w2 = _w(0.4), _w(100.0)
    return [Section((1.0, 0.0, 0.0), w1, Q_BUTTER), Section((0.0, 0.0, w2 ** 2), w2, Q_BUTTER)]


@cache
def sections(weighting: str = "wk") -> tuple[Section, ...]:
    """The second-order sections of a weighting, ``"wk"`` or ``"wd"``.

    Raises
    ------
    ValueError
        For an unknown weighting name.
    """
    name = weighting.lower()
    if name == "wk":
        w5, w6 = _w(2.37), _w(3.35)
        q5 = q6 = 0.91
        # Hs = (1 + s/(Q5 w5) + s^2/w5^2) / (1 + s/(Q6 w6) + s^2/w6^2) (w5/w6)^2
        #    = (s^2 + w5/Q5 s + w5^2) / (s^2 + w6/Q6 s + w6^2)
        hs = Section((1.0, w5 / q5, w5 ** 2), w6, q6)
        return (*_band_limits(), _transition(12.5, 12.5, 0.63), hs)
    if name == "wd":
        return (*_band_limits(), _transition(2.0, 2.0, 0.63))
    raise ValueError(f"unknown weighting '{weighting}' (known: wk, wd)")


def magnitude(f, weighting: str = "wk") -> np.ndarray:
    """Weighting factor ``|W(j 2 pi f)|`` at frequencies ``f`` (Hz)."""
    return np.abs(response(f, weighting))


def statespace(weighting: str = "wk") -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Cascade of the scaled sections as one state-space ``(A, B, C, D)``.

    Block lower-triangular: section ``i`` is driven by the output of ``i-1``.
    """
    secs = sections(weighting)
    n = 2 * len(secs)
    a = np.zeros((n, n))
    b = np.zeros(n)
    # running output y = c_run x + d_run u of the sections so far
    c_run = np.zeros(n)
    d_run = 1.0
    for i, sec in enumerate(secs):
        ai, bi, ci, di = sec.statespace()
        sl = slice(2 * i, 2 * i + 2)
        a[sl, sl] = ai
        a[sl, :] += np.outer(bi, c_run)
        b[sl] = bi * d_run
        c_new = di * c_run
        c_new[sl] += ci
        c_run, d_run = c_new, di * d_run
    return a, b, c_run, d_run


def response(f, weighting: str = "wk") -> np.ndarray:
    """Complex weighting ``W(j 2 pi f)`` at frequencies ``f`` (Hz)."""
    s = 2j * math.pi * np.asarray(f, dtype=float)
    h = np.ones_like(s)
    for sec in sections(weighting):
        h = h * sec.response(s)
    return h


@cache
def decay_rate(weighting: str = "wk") -> float:
    """Slowest decay rate of the weighting's impulse response (1/s).

    The smallest ``-Re(pole)``: for Wk and Wd the 0.4 Hz high-pass, whose
    envelope falls as ``exp(-t w1 / (2 Q))`` = ``exp(-1.78 t)``.
    """
    return float(min(-np.roots(sec.den).real.max() for sec in sections(weighting)))


def settling_time(weighting: str = "wk", tol: float = 0.01) -> float:
    """Time (s) after a start from rest until the start-up transient's envelope is below ``tol``.

    ``-ln(tol) / decay_rate``: 2.6 s for Wk and Wd at 1%.
    """
    return -math.log(tol) / decay_rate(weighting)


def fast_length(n: int) -> int:
    """The smallest ``2^a 3^b 5^c >= n``, an FFT length pocketfft handles fast."""
    best = 1 << max(int(n - 1).bit_length(), 0)
    p5 = 1
    while p5 < best:
        p35 = p5
        while p35 < best:
            m = p35
            while m < n:
                m *= 2
            best = min(best, m)
            p35 *= 3
        p5 *= 5
    return best


def nyquist_note(dt: float) -> str | None:
    """A sentence when sampling at ``dt`` (s) cannot resolve the weighting's band, else None."""
    fs = 1.0 / dt
    if fs / 2.0 >= BAND_TOP_HZ:
        return None
    return (f"sample rate {fs:g} Hz: the weighting is defined up to the 80 Hz band "
            f"({BAND_TOP_HZ:.1f} Hz), above the Nyquist frequency {fs / 2:g} Hz; "
            "content there is missing or aliased, so the weighted values are not ISO 2631-1 values")


def apply(acc: np.ndarray, dt: float, weighting: str = "wk", history_s: float = 0.0) -> np.ndarray:
    """Frequency-weight acceleration records along the last axis.

    Frequency-domain weighting with the analog ``W`` (see the module
    docstring for why), started at rest before the first sample.

    Parameters
    ----------
    acc : ndarray
        Acceleration (m/s^2), uniformly sampled with step ``dt`` along the
        last axis; leading axes are independent records.
    dt : float
        Sample step (s).
    weighting : {"wk", "wd"}
        ISO 2631-1 weighting.
    history_s : float
        Length (s) of a leading part the caller discards (a simulator's
        lead-in). Output there may carry the wrap-round of the record's end,
        so the padding is shortened by it: padding costs FFT length.

    Returns
    -------
    ndarray
        Weighted acceleration (m/s^2), same shape as ``acc``.
    """
    acc = np.asarray(acc, dtype=float)
    n = acc.shape[-1]
    nfft = fft_length(n, dt, weighting, history_s)
    # a record far from 1 in size (a +-1e-320 one: its FFT products are subnormal, losing
    # digits) is weighted divided by its peak: the weighting is linear
    scale = None
    if n:
        peak = np.maximum(acc.max(axis=-1), -acc.min(axis=-1))
        need = np.isfinite(peak) & (peak > 0) & ((peak < SAFE_PEAK[0]) | (peak > SAFE_PEAK[1]))
        if np.any(need):
            scale = np.where(need, peak, 1.0)[..., None]
            acc = acc / scale
    spec = np.fft.rfft(acc, nfft, axis=-1)
    spec *= _grid_response(nfft, float(dt), weighting)
    out = np.fft.irfft(spec, nfft, axis=-1)[..., :n]
    return out if scale is None else out * scale


def pad_seconds(weighting: str = "wk", history_s: float = 0.0) -> float:
    """Zero padding (s) :func:`apply` adds after a record: the impulse response's decay to
    :data:`PAD_DECAY` (7.8 s for Wk and Wd), less the ``history_s`` the caller discards."""
    return max(0.0, -math.log(PAD_DECAY) / decay_rate(weighting) - history_s)


def fft_length(n: int, dt: float, weighting: str = "wk", history_s: float = 0.0) -> int:
    """Samples :func:`apply` allocates per record of ``n`` samples at step ``dt`` (s): the record
    and its zero padding (:func:`pad_seconds`), rounded up to a fast FFT length.

    Callers check it against their size limit before weighting: a 3-sample record with a
    1e-9 s step pads to 7.8e9 samples (58 GiB of spectrum).
    """
    return fast_length(n + int(math.ceil(pad_seconds(weighting, history_s) / dt)))


@lru_cache(maxsize=16)
def _grid_response(nfft: int, dt: float, weighting: str) -> np.ndarray:
    """``W`` on the rfft grid of ``nfft`` samples at step ``dt`` (cached: a study reuses it)."""
    return response(np.fft.rfftfreq(nfft, dt), weighting)
