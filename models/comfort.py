"""ISO 2631-1 ride-comfort measures of a weighted acceleration record.

All functions take uniformly sampled weighted acceleration ``aw`` (m/s^2)
along the last axis, with sample step ``dt`` (s); integrals use the
trapezoidal rule, so ``wrms = sqrt(1/T int aw^2 dt)`` exactly as defined.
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


def mtvv(aw: np.ndarray, dt: float, tau: float = 1.0) -> np.ndarray:
    """Maximum transient vibration value: the largest running r.m.s. (m/s^2).

    Running r.m.s. with linear integration over the last ``tau`` seconds,
    evaluated wherever a full window fits; NaN for a record shorter than
    ``tau``.
    """
    aw = np.asarray(aw, dtype=float)
    w = int(round(tau / dt))
    if aw.shape[-1] <= w:
        return np.full(aw.shape[:-1], np.nan)
    sq = aw * aw
    cum = np.concatenate([np.zeros(aw.shape[:-1] + (1,)),
                          np.cumsum(0.5 * (sq[..., 1:] + sq[..., :-1]) * dt, axis=-1)], axis=-1)
    run = (cum[..., w:] - cum[..., :-w]) / (w * dt)
    return np.sqrt(np.maximum(run.max(axis=-1), 0.0))


def crest_factor(aw: np.ndarray, dt: float) -> np.ndarray:
    """Peak ``|aw|`` over the weighted r.m.s. (dimensionless)."""
    aw = np.asarray(aw, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.abs(aw).max(axis=-1) / rms(aw, dt)


def comfort_label(a_w: float) -> str:
    """ISO 2631-1 Annex C reaction to a weighted r.m.s. ``a_w`` (m/s^2).

    The standard's bands overlap; each overlap is split at its geometric
    mean (:data:`BOUNDARIES`).
    """
    for bound, (_, _, label) in zip(BOUNDARIES, ANNEX_C):
        if a_w < bound:
            return label
    return ANNEX_C[-1][2]


def summary(aw: np.ndarray, dt: float) -> dict:
    """All ISO 2631-1 measures of one weighted record, as plain floats.

    Returns
    -------
    dict
        ``wrms`` (m/s^2), ``vdv`` (m/s^1.75), ``mtvv`` (m/s^2),
        ``crest_factor`` (-), ``comfort`` (Annex C label) and, when the crest
        factor exceeds 9, a ``note`` that the r.m.s. method is not valid.
    """
    a = float(rms(aw, dt))
    cf = float(crest_factor(aw, dt))
    m = float(mtvv(aw, dt))
    out = {"wrms": a, "vdv": float(vdv(aw, dt)), "mtvv": None if np.isnan(m) else m,
           "crest_factor": cf, "comfort": comfort_label(a)}
    if cf > CREST_LIMIT:
        out["note"] = (f"crest factor {cf:.1f} > {CREST_LIMIT:g}: the basic r.m.s. method of "
                       "ISO 2631-1 is not valid here; judge by the VDV")
    return out
