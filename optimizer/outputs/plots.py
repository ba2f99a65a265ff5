"""PNG figures with labelled axes in SI units: the plotting infrastructure.

Fast and deterministic by construction:

- **No pyplot.** Figures are :class:`matplotlib.figure.Figure` objects drawn
  by the Agg canvas directly. pyplot's state machine (global current figure,
  backend selection, figure manager) costs 0.3 s to import and keeps every
  figure alive until it is closed.
- **One figure reused.** :func:`figure` hands out a cleared figure of the
  requested size from a small pool, and :func:`save` returns it, so a command
  that writes several plots builds one figure object per size.
- **Peak-preserving decimation.** A line with more points than the figure has
  pixel columns is drawn through each column's minimum and maximum sample
  (:func:`decimate`), so every peak that a reader can see stays exactly
  where it is.
- **Fixed margins.** The report figures set their margins in inches
  (:func:`fixed_margins`, the widest that ``tight_layout`` chose for any of
  them) instead of calling ``tight_layout``, which draws every figure once
  more to measure its text: measured, a quarter of the figures' CPU time.
- **Deterministic bytes.** PNG metadata (software name) is stripped; the same
  data give the same file.
"""
from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

#: Resolution of every PNG (dots per inch).
DPI = 110
#: Deterministic PNG bytes: no software metadata (Agg writes no timestamp).
_META = {"Software": None}
#: Cleared figures waiting to be reused, by size (inches).
_POOL: dict[tuple[float, float], list[Figure]] = {}


def figure(figsize: tuple[float, float]) -> Figure:
    """A blank figure of ``figsize`` (inches), reused from the pool when one is free."""
    key = (float(figsize[0]), float(figsize[1]))
    free = _POOL.get(key)
    if free:
        return free.pop()
    fig = Figure(figsize=key, dpi=DPI)
    FigureCanvasAgg(fig)
    return fig


def subplots(nrows: int = 1, ncols: int = 1, figsize: tuple[float, float] = (7.0, 3.4),
             **kwargs) -> tuple[Figure, object]:
    """``(figure, axes)`` as :func:`matplotlib.pyplot.subplots`, without pyplot.

    ``kwargs`` go to :meth:`matplotlib.figure.Figure.subplots` (``sharex``,
    ``squeeze``, ...).
    """
    fig = figure(figsize)
    return fig, fig.subplots(nrows, ncols, **kwargs)


#: Margins of the report figures (inches): left (tick labels and the y label; the widest
#: tight_layout chose, tyre force in N, was 0.92), right, bottom (tick labels and the x
#: label), top (the title); and the gap between stacked panels (inches).
MARGINS = {"left": 0.95, "right": 0.15, "bottom": 0.62, "top": 0.37, "gap": 0.25}


def fixed_margins(fig: Figure) -> None:
    """Set :data:`MARGINS` (inches) on ``fig``, which :func:`save` then keeps (no tight_layout)."""
    fig._qcar_fixed_margins = True
    w, h = fig.get_size_inches()
    rows = max(len(fig.get_axes()), 1)
    body = h - MARGINS["bottom"] - MARGINS["top"]
    gap = MARGINS["gap"] if rows > 1 else 0.0
    fig.subplots_adjust(left=MARGINS["left"] / w, right=1.0 - MARGINS["right"] / w,
                        bottom=MARGINS["bottom"] / h, top=1.0 - MARGINS["top"] / h,
                        hspace=gap / ((body - gap * (rows - 1)) / rows) if rows > 1 else 0.2)


def release(fig: Figure) -> None:
    """Clear ``fig`` and return it to the pool for the next :func:`figure` call."""
    fig.clear()  # also resets the subplot margins
    fig.set_layout_engine(None)  # tight_layout leaves a placeholder engine behind
    fig._qcar_fixed_margins = False
    key = tuple(float(v) for v in fig.get_size_inches())
    free = _POOL.setdefault(key, [])
    if len(free) < 2:  # a few per size is all a command needs
        free.append(fig)


def save(fig: Figure, path: Path, tight: bool = True, dpi: int = DPI) -> None:
    """Save ``fig`` as PNG at ``path`` (deterministic bytes), then release it.

    ``tight`` applies :meth:`~matplotlib.figure.Figure.tight_layout` first,
    unless the figure has :func:`fixed_margins`; a caller that sets its own
    margins passes ``tight=False`` (tight_layout draws the figure once more,
    ~0.5 s for a many-panel figure). ``dpi`` is the PNG's resolution (dots per inch).
    """
    if tight and not getattr(fig, "_qcar_fixed_margins", False):
        import warnings

        with warnings.catch_warnings():  # huge tick labels (a 1e300 m road): keep the layout, say nothing
            warnings.filterwarnings("ignore", "Tight layout not applied", UserWarning)
            fig.tight_layout()
    fig.savefig(path, format="png", dpi=dpi, metadata=_META)
    release(fig)


def columns(fig: Figure) -> int:
    """Pixel columns across ``fig``: an upper bound on any of its axes' widths."""
    return int(round(fig.get_figwidth() * DPI))


def decimate(x: np.ndarray, y: np.ndarray, ncols: int) -> tuple[np.ndarray, np.ndarray]:
    """Peak-preserving reduction of a line to at most ``2 ncols + 2`` points.

    The samples are split into ``ncols`` runs of consecutive indices (at most
    one pixel column each for a uniformly sampled ``x`` across the figure).
    Of each run the smallest and the largest sample are kept, in their
    original order, plus the line's first and last sample: the vertical
    extent drawn in every pixel column, and so every peak, is that of the full
    line. A line with at most ``2 ncols`` points, or with non-finite values,
    is returned unchanged.

    Parameters
    ----------
    x, y : ndarray, shape (T,)
        Abscissa (increasing) and ordinate of the line, any units.
    ncols : int
        Number of runs, normally the pixel columns of the figure.

    Returns
    -------
    (ndarray, ndarray)
        The kept samples' ``x`` and ``y`` (subsets of the inputs, in order).
    """
    x = np.asarray(x)
    y = np.asarray(y)
    n = y.size
    if ncols < 1 or n <= 2 * ncols or not np.all(np.isfinite(y)):
        return x, y
    run = -(-n // ncols)  # samples per run (ceiling)
    full = n // run
    keep = np.zeros(n, dtype=bool)
    keep[0] = keep[-1] = True
    body = y[:full * run].reshape(full, run)
    base = np.arange(full) * run
    keep[base + body.argmin(axis=1)] = True
    keep[base + body.argmax(axis=1)] = True
    if full * run < n:  # the short last run
        tail = y[full * run:]
        keep[full * run + tail.argmin()] = True
        keep[full * run + tail.argmax()] = True
    return x[keep], y[keep]


def line(ax, x: np.ndarray, y: np.ndarray, *args, **kwargs):
    """``ax.plot(x, y, ...)`` of a line decimated to the figure's pixel columns."""
    xd, yd = decimate(x, y, columns(ax.figure))
    return ax.plot(xd, yd, *args, **kwargs)


def time_series(path: Path, t: np.ndarray, series: Sequence[tuple[str, np.ndarray]],
                ylabel: str, title: str) -> None:
    """One axis of one or more labelled series against time (s)."""
    fig, ax = subplots(figsize=(7, 3.4))
    for label, y in series:
        line(ax, t, y, label=label, lw=0.9)
    ax.set_xlabel("time t (s)")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    if len(series) > 1:
        ax.legend(loc="best", fontsize=8)
    fixed_margins(fig)
    save(fig, path)


def stacked(path: Path, t: np.ndarray, panels: Sequence[tuple[str, Sequence[tuple[str, np.ndarray]]]],
            title: str) -> None:
    """Several panels sharing the time axis: ``(ylabel, [(label, y), ...])``."""
    fig, axes = subplots(len(panels), 1, figsize=(7, 2.6 * len(panels)), sharex=True)
    axes = np.atleast_1d(axes)
    for ax, (ylabel, series) in zip(axes, panels):
        for label, y in series:
            line(ax, t, y, label=label, lw=0.9)
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        if len(series) > 1:
            ax.legend(loc="best", fontsize=8)
    axes[-1].set_xlabel("time t (s)")
    axes[0].set_title(title)
    fixed_margins(fig)
    save(fig, path)
