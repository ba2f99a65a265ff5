"""Welch power spectral density estimate in numpy.

:func:`welch` computes what ``scipy.signal.welch(y, fs, nperseg=n)`` computes
with its defaults (periodic Hann window, 50 % overlap, constant detrend per
segment, one-sided density scaling, mean over segments), equal to it to
~1e-15 relative (tested against scipy.signal). It is written out because the
plots of ``qcar simulate`` are its only users and importing scipy.signal
costs 0.8-1.0 s of the command's start-up (it pulls in scipy.stats, scipy.sparse and
scipy.optimize).
"""
from __future__ import annotations

import numpy as np


def welch(y: np.ndarray, fs: float, nperseg: int) -> tuple[np.ndarray, np.ndarray]:
    """One-sided Welch PSD of a real record.

    Parameters
    ----------
    y : ndarray, shape (T,)
        Uniformly sampled record, any unit ``U``.
    fs : float
        Sample rate (Hz).
    nperseg : int
        Segment length (samples); clipped to ``T`` as scipy does. Segments
        overlap by ``nperseg // 2``.

    Returns
    -------
    (ndarray, ndarray)
        Frequencies (Hz), shape ``(nperseg // 2 + 1,)``, and the PSD
        (``U^2/Hz``) at them.
    """
    y = np.asarray(y, dtype=float)
    n = min(int(nperseg), y.size)
    step = n - n // 2
    count = (y.size - n // 2) // step
    window = 0.5 - 0.5 * np.cos(2.0 * np.pi * np.arange(n) / n)  # periodic Hann
    idx = step * np.arange(count)[:, None] + np.arange(n)
    seg = y[idx]
    seg = seg - seg.mean(axis=1, keepdims=True)
    spec = np.fft.rfft(seg * window, axis=1)
    p = (spec.real ** 2 + spec.imag ** 2) / (fs * np.sum(window * window))
    if n % 2:
        p[:, 1:] *= 2.0
    else:
        p[:, 1:-1] *= 2.0  # the Nyquist bin has no negative-frequency twin
    return np.fft.rfftfreq(n, 1.0 / fs), p.mean(axis=0)
