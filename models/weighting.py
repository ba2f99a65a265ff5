"""ISO 2631-1 frequency weightings Wk (vertical) and Wd (horizontal).

Each weighting is the product of second-order sections (ISO 2631-1:1997,
Annex A): band limiting (high-pass f1 = 0.4 Hz, low-pass f2 = 100 Hz,
Butterworth Q = 1/sqrt(2)), the acceleration-velocity transition ``Ht`` and,
for Wk, the upward step ``Hs``.

The sections are kept apart and realised one by one with scaled states
``[w0^2 x, w0 x']``, so every state-matrix entry is of the order of the
section's own angular frequency (at most 2 pi 100 rad/s). Multiplying them
into one 8th-order companion form gives entries near 1e12 and is useless for
time stepping and in an NLP.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from functools import cache, lru_cache

import numpy as np
from scipy import signal

Q_BUTTER = 1.0 / math.sqrt(2.0)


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
    s = 2j * math.pi * np.asarray(f, dtype=float)
    h = np.ones_like(s)
    for sec in sections(weighting):
        h = h * sec.response(s)
    return np.abs(h)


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


@lru_cache(maxsize=64)
def discrete_sos(dt: float, weighting: str = "wk") -> np.ndarray:
    """Second-order sections of the weighting discretised for step ``dt`` (s).

    Each section is discretised exactly for a piecewise-linear (first-order
    hold) input, the same hold the vehicle simulator uses. Returns an array
    for :func:`scipy.signal.sosfilt`.
    """
    rows = []
    for sec in sections(weighting):
        with warnings.catch_warnings():
            # leading zero numerator coefficients trigger a spurious warning
            warnings.simplefilter("ignore", signal.BadCoefficients)
            num, den, _ = signal.cont2discrete((list(sec.num), list(sec.den)), dt, method="foh")
        num = np.atleast_1d(np.squeeze(num))
        num = np.concatenate([np.zeros(3 - num.size), num]) if num.size < 3 else num[-3:]
        rows.append(np.concatenate([num / den[0], np.asarray(den) / den[0]]))
    return np.array(rows)


def apply(acc: np.ndarray, dt: float, weighting: str = "wk") -> np.ndarray:
    """Frequency-weight acceleration records along the last axis.

    Parameters
    ----------
    acc : ndarray
        Acceleration (m/s^2), uniformly sampled with step ``dt`` along the
        last axis; leading axes are independent records.
    dt : float
        Sample step (s).
    weighting : {"wk", "wd"}
        ISO 2631-1 weighting.

    Returns
    -------
    ndarray
        Weighted acceleration (m/s^2), filter started at rest.
    """
    return signal.sosfilt(discrete_sos(float(dt), weighting), acc, axis=-1)
