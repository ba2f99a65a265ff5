"""ISO 2631-1 ride-comfort measures of a weighted acceleration record.

All functions take uniformly sampled weighted acceleration ``aw`` (m/s^2)
along the last axis, with sample step ``dt`` (s); integrals use the
trapezoidal rule, so ``wrms = sqrt(1/T int aw^2 dt)`` exactly as defined.

Every measure reads the whole record, from t = 0: a_w and VDV as ISO 2631-1
defines them, and the MTVV and the crest factor too, so that an event early in
the record counts as much as a late one. (qcar used to skip the weighting's
2.6 s settling time for these two, and so missed a shock at 1 s.)

Start-up. The weighting starts at rest before the first sample
(:func:`qcar.models.weighting.apply`). A record that does not start at rest
(its first sample is not zero: an offset, or a vibration cut in the middle)
makes the filter ring at the start, and no record says what came before it.
:func:`start_up` measures how much that matters: each figure again with the
filter in the steady state of the first sample held constant before the
record, and a ``weighting_start_up`` warning for a figure that moves by more
than :data:`START_UP_TOL`. A record that starts from zero (a car settled
before a bump, a quiet instrument before a shock) gets none.

Scaling. Squares and fourth powers of tiny or huge records under- or
overflow (a +-1e-320 record squares to 0, a 1e200 one to inf). A measure that
comes out below :data:`TRUSTED_FROM` or not finite is computed again with the
signal divided by its peak, and multiplied back; :func:`assess` weights a
record whose peak lies outside :data:`SAFE_PEAK` divided by its peak. Every
measure of a finite record is then finite (unless it exceeds 1.8e308 itself)
and correct relatively; ordinary signals are computed once, bit for bit as
before.
"""
from __future__ import annotations

import numpy as np

from . import weighting
from .validity import Finding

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


#: Peaks (in the record's unit) between which :func:`assess` weights a record as it is;
#: outside, divided by its peak.
SAFE_PEAK = (1e-75, 1e75)

#: A measure (r.m.s., VDV, MTVV) at least this large, and finite, is exact as computed: its
#: squares (fourth powers) neither overflowed nor lost more than ~1e-28 of it to underflow.
#: Smaller or non-finite ones are computed again divided by the signal's peak.
TRUSTED_FROM = 1e-70

#: Relative change of a figure, between the weighting started at rest and started in the
#: steady state of the first sample, above which :func:`start_up` warns.
START_UP_TOL = 0.01

#: The figures :func:`start_up` compares: key, name, unit.
START_UP_FIGURES = (("wrms", "a_w", "m/s^2"), ("vdv", "VDV", "m/s^1.75"),
                    ("mtvv", "MTVV", "m/s^2"), ("crest_factor", "crest factor", "-"))


def _integral(y: np.ndarray, dt: float) -> np.ndarray:
    return dt * (y.sum(axis=-1) - 0.5 * (y[..., 0] + y[..., -1]))


def _peak(y: np.ndarray) -> np.ndarray:
    """``max |y|`` along the last axis (NaN if any sample is NaN), without an ``abs`` temporary."""
    return np.maximum(y.max(axis=-1), -y.min(axis=-1))


def _scaled(y: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    """``(y / s, s)`` with ``s`` the peak of each record whose peak is outside :data:`SAFE_PEAK`
    (1 for the others), or ``(y, None)`` when no record needs it (the common case: no copy)."""
    y = np.asarray(y, dtype=float)
    if y.shape[-1] == 0:
        return y, None
    peak = _peak(y)
    need = np.isfinite(peak) & (peak > 0) & ((peak < SAFE_PEAK[0]) | (peak > SAFE_PEAK[1]))
    if not np.any(need):
        return y, None
    s = np.where(need, peak, 1.0)
    return y / s[..., None], s


def _guarded(measure, y: np.ndarray) -> np.ndarray:
    """``measure(y)`` (homogeneous of degree 1: ``measure(c y) = c measure(y)``), with the
    records whose result is below :data:`TRUSTED_FROM` or not finite computed again divided by
    their peak. Ordinary signals are computed once, as they always were (same bytes); a
    +-1e-320 record, whose squares are 0, or a 1e200 one, whose squares are inf, get the right value.
    """
    y = np.asarray(y, dtype=float)
    with np.errstate(over="ignore", under="ignore", invalid="ignore"):  # found and redone below
        r = np.asarray(measure(y), dtype=float)
        redo = ~(np.isfinite(r) & (r >= TRUSTED_FROM))
    if y.shape[-1] == 0 or not redo.any():
        return r
    ys = y.reshape(-1, y.shape[-1])[redo.reshape(-1)]
    peak = _peak(ys)
    keep = np.isfinite(peak) & (peak > 0)  # a zero record is 0, a NaN one NaN, as computed
    if not keep.any():
        return r
    flat = r.reshape(-1).copy()
    idx = np.flatnonzero(redo.reshape(-1))[keep]
    flat[idx] = measure(ys[keep] / peak[keep, None]) * peak[keep]
    return flat.reshape(r.shape)


def _rms(y: np.ndarray, dt: float) -> np.ndarray:
    return np.sqrt(_integral(y * y, dt) / (dt * (y.shape[-1] - 1)))


def rms(y: np.ndarray, dt: float) -> np.ndarray:
    """``sqrt(1/T int y^2 dt)`` over the record (same unit as ``y``), for signals of any size
    (module docstring)."""
    return _guarded(lambda v: _rms(v, dt), y)


def _vdv(aw: np.ndarray, dt: float) -> np.ndarray:
    sq = aw * aw  # squared twice: numpy's ``aw ** 4`` goes through pow(), 12% of a study's time
    return _integral(sq * sq, dt) ** 0.25


def vdv(aw: np.ndarray, dt: float) -> np.ndarray:
    """Vibration dose value ``(int aw^4 dt)^(1/4)`` (m/s^1.75), for records of any size."""
    return _guarded(lambda v: _vdv(v, dt), aw)


def _mtvv(aw: np.ndarray, dt: float, w: int) -> np.ndarray:
    sq = aw * aw
    cum = np.concatenate([np.zeros(aw.shape[:-1] + (1,)),
                          np.cumsum(0.5 * (sq[..., 1:] + sq[..., :-1]) * dt, axis=-1)], axis=-1)
    run = (cum[..., w:] - cum[..., :-w]) / (w * dt)
    return np.sqrt(np.maximum(run.max(axis=-1), 0.0))


def mtvv(aw: np.ndarray, dt: float, tau: float = 1.0) -> np.ndarray:
    """Maximum transient vibration value: the largest running r.m.s. (m/s^2).

    Running r.m.s. with linear integration over the last ``tau`` seconds,
    evaluated wherever a full window fits, from t = 0 on; NaN when no window
    of ``tau`` fits. Records of any size (module docstring).
    """
    aw = np.asarray(aw, dtype=float)
    w = int(round(tau / dt))
    if aw.shape[-1] <= w:
        return np.full(aw.shape[:-1], np.nan)
    return _guarded(lambda v: _mtvv(v, dt, w), aw)


def crest_factor(aw: np.ndarray, dt: float) -> np.ndarray:
    """Peak ``|aw|`` over the weighted r.m.s. (dimensionless), both over the whole record.

    NaN for fewer than two samples and for a zero record.
    """
    aw = np.asarray(aw, dtype=float)
    if aw.shape[-1] < 2:
        return np.full(aw.shape[:-1], np.nan)
    with np.errstate(divide="ignore", invalid="ignore"):
        return _peak(aw) / rms(aw, dt)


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


def summary(aw: np.ndarray, dt: float, scale: float = 1.0) -> dict:
    """All ISO 2631-1 measures of one weighted record, as plain floats, from t = 0.

    ``scale`` multiplies the figures in m/s^2 and m/s^1.75 (and decides the
    label): ``aw`` may be a record divided by its peak (:func:`assess`).

    Returns
    -------
    dict
        ``wrms`` (m/s^2), ``vdv`` (m/s^1.75), ``mtvv`` (m/s^2),
        ``crest_factor`` (-), ``comfort`` (Annex C label) and, when the crest
        factor exceeds 9, a ``note`` that the r.m.s. method is not valid.
    """
    a = float(rms(aw, dt)) * scale
    cf = float(crest_factor(aw, dt))
    m = float(mtvv(aw, dt)) * scale
    out = {"wrms": a, "vdv": float(vdv(aw, dt)) * scale, "mtvv": None if np.isnan(m) else m,
           "crest_factor": None if np.isnan(cf) else cf, "comfort": comfort_label(a)}
    if np.isnan(m):
        out["mtvv_note"] = "MTVV needs 1 s of record (its running r.m.s. window)"
    if np.isfinite(cf) and cf > CREST_LIMIT:
        out["note"] = (f"crest factor {cf:.1f} > {CREST_LIMIT:g}: the basic r.m.s. method of "
                       "ISO 2631-1 is not valid here; judge by the VDV")
    return out


def assess(acc: np.ndarray, dt: float, weighting_name: str = "wk") -> tuple[dict, list[Finding]]:
    """:func:`summary` of a record weighted from rest, and its :func:`start_up` findings.

    A record whose peak lies outside :data:`SAFE_PEAK` is weighted and scored
    divided by its peak, and the figures multiplied back: a +-1e-320 record's
    weighted samples would be subnormal, with a few bits left, and its crest
    factor garbage; divided by the peak they are ordinary numbers.

    Parameters
    ----------
    acc : ndarray (T,)
        Unweighted acceleration (m/s^2), step ``dt`` (s).
    weighting_name : {"wk", "wd"}
        The weighting.
    """
    acc = np.asarray(acc, dtype=float)
    _, s = _scaled(acc)
    scale = 1.0 if s is None else float(s)
    unit = acc if s is None else acc / scale
    res = summary(weighting.apply(unit, dt, weighting_name), dt, scale)
    return res, start_up(unit, dt, weighting_name, res, scale)


def start_up(acc: np.ndarray, dt: float, weighting_name: str = "wk",
             at_rest: dict | None = None, scale: float = 1.0) -> list[Finding]:
    """``weighting_start_up`` findings: the figures that depend on how the weighting starts.

    The weighting filter starts at rest before the first sample. The other
    start this compares with is the filter in the steady state of the first
    sample ``acc[0]`` held constant before the record. Wk and Wd have zero
    gain at 0 Hz (the 0.4 Hz high-pass), so that start gives exactly the
    response at rest to ``acc - acc[0]``: the frequency-domain weighting of
    the record less its first sample. A figure whose two values differ by more
    than :data:`START_UP_TOL` of the larger gets a finding; a record whose
    first sample is 0 gets none.

    Parameters
    ----------
    acc : ndarray (T,)
        Unweighted acceleration (m/s^2), step ``dt`` (s).
    weighting_name : {"wk", "wd"}
        The weighting used.
    at_rest : dict, optional
        :func:`summary` of the record weighted from rest, if already computed.
    scale : float
        The record is ``acc * scale`` (:func:`assess`); figures and messages are scaled.

    Returns
    -------
    list of Finding
        ``value`` is the difference of the two values and ``limit`` the
        threshold, both in the figure's unit.
    """
    acc = np.asarray(acc, dtype=float)
    first = float(acc[0])
    if first == 0.0:
        return []
    if at_rest is None:
        at_rest = summary(weighting.apply(acc, dt, weighting_name), dt, scale)
    held = summary(weighting.apply(acc - first, dt, weighting_name), dt, scale)
    out = []
    for key, name, unit in START_UP_FIGURES:
        rest, alt = at_rest.get(key), held.get(key)
        if rest is None or alt is None or not (np.isfinite(rest) and np.isfinite(alt)):
            continue
        diff, big = abs(rest - alt), max(abs(rest), abs(alt))
        limit = START_UP_TOL * big
        if diff > limit:
            u = "" if unit == "-" else f" {unit}"
            out.append(Finding(
                "weighting_start_up",
                f"the {name} depends on the weighting filter's start: {rest:.4g}{u} with the filter at "
                f"rest before the first sample, {alt:.4g}{u} with it in the steady state of the first "
                f"sample ({first * scale:.4g} m/s^2) held before the record, {100 * diff / big:.3g}% "
                "apart; the record does not start at rest and what came before it is unknown",
                diff, limit))
    return out
