"""Compiled kernel of the event-located exact stepper (optional: needs numba).

The same algorithm as :class:`models.nonlinear._Stepper` and the lockstep loop of
:func:`models.nonlinear._simulate`, step by step and design by design in machine code: the lockstep
screen (the region's rows ``P`` applied to ``[x, u, slope, 1]``), and for a flagged step the Taylor
polynomials of the switch values, sampled at the grid, each root by Newton's method inside its
bracket, several events per step. Regions are built in Python: when the kernel meets a region it
has not been given, it returns at the start of that step (nothing of the step is kept), and is
called again once the region exists.
"""
from __future__ import annotations

import numpy as np

try:
    from numba import njit
except ImportError:  # pragma: no cover - the NumPy stepper is used instead
    njit = None

AVAILABLE = njit is not None


def _horner(c, n, s):
    out = 0.0
    for j in range(n - 1, -1, -1):
        out = out * s + c[j]
    return out


def _series(tz, nterm, m, x, z):
    """``z[a] = sum_q tz[q, a] x**q`` for the ``m`` state entries: the state at the step
    fraction ``x`` from its Taylor terms ``tz``."""
    for a in range(m):
        acc = 0.0
        pw = 1.0
        for q in range(nterm):
            acc += tz[q, a] * pw
            pw *= x
        z[a] = acc


def _dhorner(c, n, s):
    out = 0.0
    for j in range(n - 1, 0, -1):
        out = out * s + j * c[j]
    return out


def _root(c, n, a, b):
    fa = _horner(c, n, a)
    if fa == 0.0:
        return a
    fb = _horner(c, n, b)
    x = a - fa * (b - a) / (fb - fa)
    for _ in range(100):
        fx = _horner(c, n, x)
        if fx == 0.0:
            return x
        if (fx > 0.0) == (fa > 0.0):
            a = x
            fa = fx
        else:
            b = x
        d = _dhorner(c, n, x)
        xn = x - fx / d if d != 0.0 else 0.5 * (a + b)
        if not (a <= xn <= b):
            xn = 0.5 * (a + b)
        if abs(xn - x) <= 1e-16 or b - a <= 1e-16:
            return xn
        x = xn
    return x


def _find(rcode, rindex, rcount, i, code):
    """The index of design i's region ``code`` in the region arrays, or -1 (not built yet)."""
    for j in range(rcount[i]):
        if rcode[i, j] == code:
            return rindex[i, j]
    return -1


def _run(P, T, J, W, rcode, rindex, rcount, hist, road, h, k0, code0, flips, nfl, counters, track, ns, n2,
         grid, max_events):
    """Step every design from ``k0[i]`` in region ``code0[i]`` to the end of ``hist``.

    Design i's regions are ``rcode[i, :rcount[i]]`` (bit j: switch j on), at ``rindex`` in the
    region arrays ``P`` (lockstep rows), ``T`` (Taylor stacks) and ``J`` (their last terms).

    Returns ``(0, -1, 0)`` when done, ``(1, i, code)`` when design i needs region ``code``
    (``k0``/``code0`` then hold where to resume), ``(2, i, code)`` for a region whose Taylor
    series does not converge over a step (the caller uses the NumPy stepper).
    """
    nd = hist.shape[1]
    nt = hist.shape[0]
    m = n2 + 3
    zin = np.empty(m)
    z = np.empty(m)
    tz = np.empty((T.shape[1], m))
    c = np.empty((T.shape[1], ns))
    cj = np.empty(T.shape[1])
    o = np.empty(P.shape[1])
    loc_t = np.empty(max_events + ns)
    loc_j = np.empty(max_events + ns, np.int64)
    loc_on = np.empty(max_events + ns, np.int64)
    roots = np.empty(ns)
    for i in range(nd):
        k = k0[i]
        code = code0[i]
        r = _find(rcode, rindex, rcount, i, code)
        if r < 0:
            return 1, i, code
        while k < nt - 1:
            for a in range(n2):
                zin[a] = hist[k, i, a]
            zin[n2] = road[k, 0]
            zin[n2 + 1] = road[k, 1]
            zin[n2 + 2] = 1.0
            pr = P[r]
            for a in range(pr.shape[0]):
                acc = 0.0
                for b in range(m):
                    acc += pr[a, b] * zin[b]
                o[a] = acc
            flagged = False
            for j in range(ns):
                sg = 1.0 if (code >> j) & 1 else -1.0
                g1 = o[n2 + j] * sg
                g0 = o[n2 + ns + j] * sg
                d1 = o[n2 + 2 * ns + j] * sg
                d0 = o[n2 + 3 * ns + j] * sg
                if g1 < 0.0 or g0 < 0.0:
                    flagged = True
                elif d0 < 0.0 and d1 > 0.0 and min(g0, g1) < max(-d0, d1):
                    flagged = True
            if not flagged:
                for a in range(n2):
                    hist[k + 1, i, a] = o[a]
                k += 1
                continue
            # the event step: redo it in Taylor form, locating each switching instant
            t_start = k * h
            for a in range(m):
                z[a] = zin[a]
            cur = code
            tau = 0.0
            nev = 0
            nloc = 0
            need = -1
            while h - tau > 1e-15 * h:
                r = _find(rcode, rindex, rcount, i, cur)
                if r < 0:
                    need = cur
                    break
                jr = J[r]
                if jr < 0:
                    k0[i] = k
                    code0[i] = code
                    return 2, i, cur
                width = h - tau
                ratio = width / h
                nterm = jr + 1
                for q in range(nterm):
                    for a in range(m):
                        acc = 0.0
                        for b in range(m):
                            acc += T[r, q, a, b] * z[b]
                        tz[q, a] = acc
                pw = 1.0
                for q in range(nterm):
                    for s_ in range(ns):
                        acc = 0.0
                        for a in range(m):
                            acc += tz[q, a] * W[i, s_, a]
                        c[q, s_] = acc * pw
                    pw *= ratio
                row = -1
                if nev < max_events:
                    for gi in range(grid):
                        sig = (gi + 1.0) / grid
                        for s_ in range(ns):
                            for q in range(nterm):
                                cj[q] = c[q, s_]
                            sg = 1.0 if (cur >> s_) & 1 else -1.0
                            if _horner(cj, nterm, sig) * sg < 0.0:
                                row = gi
                                break
                        if row >= 0:
                            break
                if row < 0:
                    _series(tz, nterm, m, ratio, z)
                    tau += width
                    continue
                sa = row / grid
                sb = (row + 1.0) / grid
                smin = 2.0
                for s_ in range(ns):
                    roots[s_] = 2.0
                    for q in range(nterm):
                        cj[q] = c[q, s_]
                    sg = 1.0 if (cur >> s_) & 1 else -1.0
                    if _horner(cj, nterm, sb) * sg < 0.0:
                        if _horner(cj, nterm, sa) * sg < 0.0:
                            roots[s_] = sa
                        else:
                            roots[s_] = _root(cj, nterm, sa, sb)
                        smin = min(smin, roots[s_])
                x = smin * ratio
                _series(tz, nterm, m, x, z)
                tau += smin * width
                for s_ in range(ns):
                    if roots[s_] <= smin + 1e-14:
                        cur ^= 1 << s_
                        nev += 1
                        if track[s_]:
                            loc_t[nloc] = t_start + tau
                            loc_j[nloc] = s_
                            loc_on[nloc] = (cur >> s_) & 1
                            nloc += 1
            if need >= 0:
                k0[i] = k
                code0[i] = code
                return 1, i, need
            # the step is done: keep it
            for e in range(nloc):
                if nfl[0] < flips.shape[0]:
                    flips[nfl[0], 0] = i
                    flips[nfl[0], 1] = loc_j[e]
                    flips[nfl[0], 2] = loc_t[e]
                    flips[nfl[0], 3] = loc_on[e]
                    nfl[0] += 1
            counters[0] += nev
            for a in range(n2):
                hist[k + 1, i, a] = z[a]
            if cur != code:
                code = cur
                r = _find(rcode, rindex, rcount, i, code)
            k += 1
        k0[i] = nt - 1
        code0[i] = code
    return 0, -1, 0


if AVAILABLE:
    _horner = njit(cache=True)(_horner)
    _series = njit(cache=True)(_series)
    _dhorner = njit(cache=True)(_dhorner)
    _root = njit(cache=True)(_root)
    _find = njit(cache=True)(_find)
    run = njit(cache=True)(_run)
else:  # pragma: no cover
    run = None
