"""ISO 2631-1 ride-comfort measures of a weighted acceleration record.

All functions take uniformly sampled weighted acceleration ``aw`` (m/s^2)
along the last axis, with sample step ``dt`` (s); integrals use the
trapezoidal rule, so ``wrms = sqrt(1/T int aw^2 dt)`` exactly as defined.

Start-up. A weighting filter started at rest on a record that begins
abruptly rings for a few seconds (a 1 Hz sine: the 1 s running r.m.s. +6%,
the peak +5%; a 2 Hz sine's peak +14%). Following ISO 8041 instrument
practice (a measurement starts once the weighting filter has settled after
switch-on), the MTVV and the crest factor are read from ``settle_s`` on:
:func:`qcar.models.weighting.settling_time`, 2.6 s for Wk and Wd, after which
the start-up transient's envelope is below 1% (1 Hz sine: MTVV +0.05%).
The simulator's filter starts at rest at the start of its lead-in, so for
it ``settle_s`` is what the lead-in has not already covered (0 by default).
The dose measures a_w and VDV integrate the whole record, as ISO 2631-1
defines them.
"""
from __future__ import annotations

import numpy as np

#: Crest factor above which the basic (r.m.s.) method is not valid (ISO 2631-1, 6.2.1).
CREST_LIMIT = 9.0

#: Annex C comfort bands (m/s^2) as printed; they overlap.
ANNEX_C = (
    (0.0, 0.315, "not uncomfortable"),
    (0.315, 0.63, "a little uncomfortable"),
    (0.5, 1.0, "fairly uncomfortable"),
    (0.8, 1.6, "uncomfortable"),
    (1.25, 2.5, "very uncomfortable"),
    (2.0, float("inf"), "extremely uncomfortable"),
)

#: Label boundaries used here: the geometric mean of each overlap
#: (0.315 | sqrt(0.5*0.63) | sqrt(0.8*1.0) | sqrt(1.25*1.6) | sqrt(2.0*2.5)).
BOUNDARIES = (0.315, float(np.sqrt(0.5 * 0.63)), float(np.sqrt(0.8 * 1.0)),
              float(np.sqrt(1.25 * 1.6)), float(np.sqrt(2.0 * 2.5)))


def _integral(y: np.ndarray, dt: float) -> np.ndarray:
    return dt * (y.sum(axis=-1) - 0.5 * (y[..., 0] + y[..., -1]))


def rms(y: np.ndarray, dt: float) -> np.ndarray:
    """``sqrt(1/T int y^2 dt)`` over the record (same unit as ``y``)."""
    y = np.asarray(y, dtype=float)
    return np.sqrt(_integral(y * y, dt) / (dt * (y.shape[-1] - 1)))


def vdv(aw: np.ndarray, dt: float) -> np.ndarray:
    """Vibration dose value ``(int aw^4 dt)^(1/4)`` (m/s^1.75)."""
    aw = np.asarray(aw, dtype=float)
    sq = aw * aw  # squared twice: numpy's ``aw ** 4`` goes through pow(), 12% of a study's time
    return _integral(sq * sq, dt) ** 0.25


def _settled(aw: np.ndarray, dt: float, settle_s: float) -> np.ndarray:
    return np.asarray(aw, dtype=float)[..., int(round(settle_s / dt)):]


def mtvv(aw: np.ndarray, dt: float, tau: float = 1.0, settle_s: float = 0.0) -> np.ndarray:
    """Maximum transient vibration value: the largest running r.m.s. (m/s^2).

    Running r.m.s. with linear integration over the last ``tau`` seconds,
    evaluated wherever a full window fits after ``settle_s`` (s, the
    weighting filter's start-up, see the module docstring); NaN when no
    window of ``tau`` fits.
    """
    aw = _settled(aw, dt, settle_s)
    w = int(round(tau / dt))
    if aw.shape[-1] <= w:
        return np.full(aw.shape[:-1], np.nan)
    sq = aw * aw
    cum = np.concatenate([np.zeros(aw.shape[:-1] + (1,)),
                          np.cumsum(0.5 * (sq[..., 1:] + sq[..., :-1]) * dt, axis=-1)], axis=-1)
    run = (cum[..., w:] - cum[..., :-w]) / (w * dt)
    return np.sqrt(np.maximum(run.max(axis=-1), 0.0))


def crest_factor(aw: np.ndarray, dt: float, settle_s: float = 0.0) -> np.ndarray:
    """Peak ``|aw|`` over the weighted r.m.s. (dimensionless), both after ``settle_s`` (s).

    NaN when fewer than two samples are left after ``settle_s``.
    """
    aw = _settled(aw, dt, settle_s)
    if aw.shape[-1] < 2:
        return np.full(aw.shape[:-1], np.nan)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.abs(aw).max(axis=-1) / rms(aw, dt)


def comfort_label(a_w: float) -> str | None:
    """ISO 2631-1 Annex C reaction to a weighted r.m.s. ``a_w`` (m/s^2).

    The standard's bands overlap; each overlap is split at its geometric
    mean (:data:`BOUNDARIES`). A non-finite ``a_w`` gets no label (None): an
    overflowed record is not "extremely uncomfortable".
    """
    if not np.isfinite(a_w):
        return None
    for bound, (_, _, label) in zip(BOUNDARIES, ANNEX_C):
        if a_w < bound:
            return label
    return ANNEX_C[-1][2]


def summary(aw: np.ndarray, dt: float, settle_s: float = 0.0) -> dict:
    """All ISO 2631-1 measures of one weighted record, as plain floats.

    ``settle_s`` (s) is the weighting filter's start-up excluded from the MTVV
    and the crest factor (module docstring).

    Returns
    -------
    dict
        ``wrms`` (m/s^2), ``vdv`` (m/s^1.75), ``mtvv`` (m/s^2),
        ``crest_factor`` (-), ``comfort`` (Annex C label) and, when the crest
        factor exceeds 9, a ``note`` that the r.m.s. method is not valid.
    """
    a = float(rms(aw, dt))
    cf = float(crest_factor(aw, dt, settle_s))
    m = float(mtvv(aw, dt, settle_s=settle_s))
    out = {"wrms": a, "vdv": float(vdv(aw, dt)), "mtvv": None if np.isnan(m) else m,
           "crest_factor": None if np.isnan(cf) else cf, "comfort": comfort_label(a)}
    if np.isnan(m):
        out["mtvv_note"] = (f"MTVV needs {settle_s + 1.0:.3g} s of record (the weighting's "
                            f"{settle_s:.3g} s start-up and a 1 s window)")
    if np.isfinite(cf) and cf > CREST_LIMIT:
        out["note"] = (f"crest factor {cf:.1f} > {CREST_LIMIT:g}: the basic r.m.s. method of "
                       "ISO 2631-1 is not valid here; judge by the VDV")
    return out
