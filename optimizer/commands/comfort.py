"""``qcar comfort``: ISO 2631-1 metrics of a measured acceleration record."""
from __future__ import annotations

import argparse
import json

from ..errors import UsageError

DESCRIPTION = (
    "ISO 2631-1 metrics of a measured acceleration record: a CSV with time column t (s) and an "
    "acceleration column (m/s^2), uniformly sampled. Prints a_w (m/s^2), VDV (m/s^1.75), "
    "MTVV (m/s^2), crest factor and the Annex C comfort label. The column is seat_acc when "
    "there is one (qcar's own timeseries.csv), else the one column whose name says acceleration "
    "(acc, accel, acceleration, a, ax, ay, az, *_acc); otherwise name it with --column."
)

#: Name tokens (split at non-alphanumerics) that mark a column as an acceleration.
ACC_TOKENS = frozenset({"a", "acc", "accel", "acceleration", "ax", "ay", "az"})


def is_acceleration(name: str) -> bool:
    """True if a column name clearly says acceleration (``seat_acc``, ``az``, ``accel_z``)."""
    import re

    tokens = [t for t in re.split(r"[^0-9a-z]+", str(name).lower()) if t]
    return any(t in ACC_TOKENS or t.startswith("accel") for t in tokens)


def choose_column(columns: list[str], path: str) -> str:
    """The acceleration column of a record when ``--column`` is not given.

    ``seat_acc`` (qcar's unweighted seat acceleration) when present, else the
    only column that :func:`is_acceleration`; anything else needs
    ``--column``. Raises :class:`UsageError` naming the columns.
    """
    others = [c for c in columns if c != "t"]
    if not others:
        raise UsageError(f"{path} has no acceleration column after 't'")
    if "seat_acc" in others:
        return "seat_acc"
    acc = [c for c in others if is_acceleration(c)]
    if len(acc) == 1:
        return acc[0]
    which = (f"several columns look like accelerations ({', '.join(map(str, acc))})" if acc
             else f"no column is clearly an acceleration (columns: {', '.join(map(str, others))})")
    raise UsageError(f"{path}: {which}; name the acceleration column (m/s^2) with --column")


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``qcar comfort``."""
    p.add_argument("file", metavar="FILE.csv", help="CSV with column t (s) and acceleration (m/s^2)")
    p.add_argument("--column", metavar="NAME", default=None,
                   help="acceleration column, m/s^2 (default: seat_acc, else the one column named "
                        "as an acceleration)")
    p.add_argument("--weighting", choices=("wk", "wd"), default="wk",
                   help="wk: vertical, seated (default); wd: horizontal")
    p.add_argument("--json", action="store_true", help="print the metrics as JSON")


def read_record(path: str, column: str | None):
    """Time step (s), acceleration samples (m/s^2) and the column name."""
    from pathlib import Path

    import numpy as np
    import pandas as pd

    if not Path(path).is_file():
        raise UsageError(f"no such file: {path}")
    try:
        df = pd.read_csv(path)
    except Exception as exc:  # pandas raises several types for malformed CSV
        raise UsageError(f"cannot read {path} as CSV: {str(exc).splitlines()[0]}") from None
    if "t" not in df.columns:
        raise UsageError(f"{path} has no time column 't' (columns: {', '.join(map(str, df.columns))})")
    if column is None:
        column = choose_column(list(df.columns), path)
    elif column not in df.columns:
        raise UsageError(f"{path} has no column '{column}' (columns: {', '.join(map(str, df.columns))})")
    try:
        t = df["t"].to_numpy(dtype=float)
        a = df[column].to_numpy(dtype=float)
    except ValueError:
        raise UsageError(f"columns t and {column} of {path} must be numeric") from None
    if t.size < 3:
        raise UsageError(f"{path} needs at least 3 samples")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(a))):
        raise UsageError(f"{path}: t and {column} must be finite numbers (found NaN or inf)")
    steps = np.diff(t)
    dt = float(np.mean(steps))
    if dt <= 0 or np.max(np.abs(steps - dt)) > 1e-6 * dt + 1e-12:
        raise UsageError(f"{path}: time step is not uniform (min {steps.min():g} s, max {steps.max():g} s)")
    return dt, a, column


def run(args: argparse.Namespace) -> int:
    """Run ``qcar comfort``."""
    import sys

    from qcar.models import comfort, weighting

    dt, acc, column = read_record(args.file, args.column)
    note = weighting.nyquist_note(dt)
    aw = weighting.apply(acc, dt, args.weighting)
    # the record starts abruptly: MTVV and crest factor wait for the filter to settle
    settle = weighting.settling_time(args.weighting)
    res = comfort.summary(aw, dt, settle)
    res = {"column": column, "weighting": args.weighting, "dt": dt, "duration": dt * (acc.size - 1),
           "unweighted_rms": float(comfort.rms(acc, dt)), "settle_s": settle, **res}
    if note:
        res["sampling_note"] = note
        print(f"qcar comfort: warning: {note}", file=sys.stderr)
    from .simulate import number, require_finite

    require_finite({"seat": {k: res[k] for k in ("wrms", "vdv", "mtvv", "crest_factor")},
                    "record": {"unweighted_rms": res["unweighted_rms"]}})
    if args.json:
        print(f"qcar comfort: column {column} (m/s^2) of {args.file}", file=sys.stderr)
        from ..output import clean

        print(json.dumps(clean(res), indent=2))
        return 0
    print(f"{args.file}: column {column}, {acc.size} samples at {1 / dt:g} Hz, "
          f"weighting {args.weighting.capitalize()} (ISO 2631-1)")
    for key, unit in (("wrms", "m/s^2"), ("vdv", "m/s^1.75"), ("mtvv", "m/s^2"),
                      ("crest_factor", "-"), ("unweighted_rms", "m/s^2")):
        v = res[key]
        print(f"  {key:<16s} {number(v):>10s} {unit}")
    print(f"  {'comfort':<16s} {res['comfort']}")
    for k in ("note", "mtvv_note", "sampling_note"):
        if k in res:
            print(f"  note: {res[k]}")
    return 0
