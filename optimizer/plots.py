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
- **Deterministic bytes.** PNG metadata (software name) is stripped; the same
  data give the same file.
- **Rendered side by side.** Inside :func:`parallel`, :func:`save` hands a
  figure to a forked child process when a CPU is free and goes on building
  the next one: layout, rasterising and PNG encoding (0.1-0.5 s a figure) are
  most of a command's fixed work, and each figure's bytes are the same as
  when rendered in the parent (tested).
"""
from __future__ import annotations

import os
import sys
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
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
#: Rendering children inside :func:`parallel`: slots, and (pid, pipe, path) of each running one.
_FORK: dict = {"slots": 0, "running": []}


class PlotError(RuntimeError):
    """A figure rendered in a child process could not be written."""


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


def release(fig: Figure) -> None:
    """Clear ``fig`` and return it to the pool for the next :func:`figure` call."""
    fig.clear()  # also resets the subplot margins
    fig.set_layout_engine(None)  # tight_layout leaves a placeholder engine behind
    key = tuple(float(v) for v in fig.get_size_inches())
    free = _POOL.setdefault(key, [])
    if len(free) < 2:  # a few per size is all a command needs
        free.append(fig)


def save(fig: Figure, path: Path, tight: bool = True, dpi: int = DPI) -> None:
    """Save ``fig`` as PNG at ``path`` (deterministic bytes), then release it.

    ``tight`` applies :meth:`~matplotlib.figure.Figure.tight_layout` first;
    a caller that sets fixed margins passes ``tight=False`` (tight_layout
    draws the figure once more, ~0.5 s for a many-panel figure). ``dpi`` is
    the PNG's resolution (dots per inch). Inside :func:`parallel` the file
    may be written by a child process: it exists once the ``with`` block ends.
    """
    if not (_FORK["slots"] and _free_slot() and _fork_render(fig, path, tight, dpi)):
        _render(fig, path, tight, dpi)
    release(fig)


def _render(fig: Figure, path: Path, tight: bool, dpi: int) -> None:
    if tight:
        fig.tight_layout()
    fig.savefig(path, format="png", dpi=dpi, metadata=_META)


def render_slots() -> int:
    """Child processes :func:`parallel` uses by default: the CPUs this process may
    run on, less the one it runs on; 0 where fork is not safe (not Linux)."""
    if not sys.platform.startswith("linux"):
        return 0
    return max(0, min(len(os.sched_getaffinity(0)), 8) - 1)


@contextmanager
def parallel(slots: int | None = None) -> Iterator[None]:
    """Let :func:`save` render figures in up to ``slots`` forked children.

    The block waits for every child at its end and raises :class:`PlotError`
    if one failed; on an exception (Ctrl-C included) the children are killed
    and reaped before it propagates, so no file is written afterwards.
    ``slots`` defaults to :func:`render_slots`; 0 renders in this process.
    """
    slots = render_slots() if slots is None else max(0, int(slots))
    outer = _FORK["slots"]
    _FORK["slots"] = slots if not outer else outer
    try:
        yield
    except BaseException:
        _reap(kill=True)
        raise
    finally:
        _FORK["slots"] = outer
    _reap(kill=False)


def _free_slot() -> bool:
    """True when fewer children than slots are still rendering (finished ones are reaped;
    :class:`PlotError` if one of them failed)."""
    still, done = [], []
    for job in _FORK["running"]:
        pid, status = os.waitpid(job[0], os.WNOHANG)
        (done if pid else still).append((job, status))
    _FORK["running"] = [job for job, _ in still]
    for job, status in done:
        _check(job, status)
    return len(still) < _FORK["slots"]


def _fork_render(fig: Figure, path: Path, tight: bool, dpi: int) -> bool:
    """Render ``fig`` in a forked child; False if the fork failed (render here)."""
    sys.stdout.flush()
    sys.stderr.flush()
    r, w = os.pipe()
    try:
        pid = os.fork()
    except OSError:
        os.close(r)
        os.close(w)
        return False
    if pid == 0:  # the child: render, report, and leave without running any parent cleanup
        code = 1
        try:
            import signal

            signal.signal(signal.SIGINT, signal.SIG_DFL)  # Ctrl-C ends the child at once
            os.close(r)
            from .process import die_with_parent

            die_with_parent()
            _render(fig, path, tight, dpi)
            code = 0
        except BaseException as exc:  # noqa: BLE001 - reported to the parent through the pipe
            try:
                os.write(w, f"{type(exc).__name__}: {exc}".encode()[:4000])
            except BaseException:  # noqa: BLE001
                pass
        finally:
            os._exit(code)
    os.close(w)
    _FORK["running"].append((pid, r, Path(path)))
    return True


def _check(job, status: int) -> None:
    """Close the child's pipe; raise :class:`PlotError` unless it exited 0."""
    pid, r, path = job
    with os.fdopen(r, "rb") as f:
        msg = f.read().decode(errors="replace")
    if not os.WIFEXITED(status) or os.WEXITSTATUS(status) != 0:
        raise PlotError(f"could not write {path.name}: {msg or f'renderer ended with status {status}'}")


def _reap(kill: bool) -> None:
    """Wait for every rendering child (after SIGKILL when ``kill``); raise the first failure."""
    import signal

    jobs, _FORK["running"] = _FORK["running"], []
    first = None
    for job in jobs:
        if kill:
            try:
                os.kill(job[0], signal.SIGKILL)
            except ProcessLookupError:
                pass
        _, status = os.waitpid(job[0], 0)
        try:
            _check(job, status)
        except PlotError as exc:
            first = first or exc
    if first is not None and not kill:
        raise first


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
    save(fig, path)
