"""PNG figures with labelled axes in SI units (non-interactive backend)."""
from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

# Deterministic PNG bytes: no timestamp or software metadata.
_META = {"Software": None}


def save(fig, path: Path) -> None:
    """Save ``fig`` as PNG at ``path`` and close it."""
    fig.tight_layout()
    fig.savefig(path, format="png", dpi=110, metadata=_META)
    plt.close(fig)


def time_series(path: Path, t: np.ndarray, series: Sequence[tuple[str, np.ndarray]],
                ylabel: str, title: str) -> None:
    """One axis of one or more labelled series against time (s)."""
    fig, ax = plt.subplots(figsize=(7, 3.4))
    for label, y in series:
        ax.plot(t, y, label=label, lw=0.9)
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
    fig, axes = plt.subplots(len(panels), 1, figsize=(7, 2.6 * len(panels)), sharex=True)
    axes = np.atleast_1d(axes)
    for ax, (ylabel, series) in zip(axes, panels):
        for label, y in series:
            ax.plot(t, y, label=label, lw=0.9)
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        if len(series) > 1:
            ax.legend(loc="best", fontsize=8)
    axes[-1].set_xlabel("time t (s)")
    axes[0].set_title(title)
    save(fig, path)
