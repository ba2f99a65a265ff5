"""``qcar comfort``: ISO 2631-1 metrics of a measured acceleration record."""
from __future__ import annotations

import argparse
import json

from ..formulation.errors import UsageError

DESCRIPTION = (
    "ISO 2631-1 metrics of a measured acceleration record: a CSV (fields separated by ',', ';' or "
    "tab, decimals with '.') with a time column (s: t, time, time_s, t_s in any case, or "
    "--time-column) and an acceleration column (m/s^2), uniformly sampled. Prints a_w (m/s^2), "
    "VDV (m/s^1.75), MTVV (m/s^2) and crest factor, all read from t = 0, the Annex C comfort "
    "label and warnings. The column is seat_acc when there is one (qcar's own timeseries.csv), "
    "else the one column whose name says acceleration (acc, accel, acceleration, a, ax, ay, az, "
    "*_acc); otherwise name it with --column."
)

#: Time column names recognised without ``--time-column`` (compared case-insensitively).
TIME_NAMES = ("t", "time", "time_s", "t_s")

#: Name tokens (split at non-alphanumerics) that mark a column as an acceleration.
ACC_TOKENS = frozenset({"a", "acc", "accel", "acceleration", "ax", "ay", "az"})


def is_acceleration(name: str) -> bool:
    """True if a column name clearly says acceleration (``seat_acc``, ``az``, ``accel_z``)."""
    import re

    tokens = [t for t in re.split(r"[^0-9a-z]+", str(name).lower()) if t]
    return any(t in ACC_TOKENS or t.startswith("accel") for t in tokens)


def choose_time(columns: list[str], path: str, given: str | None) -> str:
    """The time column: ``given`` (``--time-column``) if set, else the one column named like
    :data:`TIME_NAMES` in any case. Raises :class:`UsageError` for none or several."""
    names = ", ".join(map(str, columns))
    if given is not None:
        if given not in columns:
            raise UsageError(f"{path} has no column '{given}' (columns: {names})")
        return given
    found = [c for c in columns if str(c).strip().lower() in TIME_NAMES]
    if len(found) == 1:
        return found[0]
    if found:
        raise UsageError(f"{path} has several time columns ({', '.join(map(str, found))}); "
                         "name the one in s with --time-column")
    raise UsageError(f"{path} has no time column ({', '.join(TIME_NAMES)}, in any case; columns: "
                     f"{names}); name the one in s with --time-column")


def choose_column(columns: list[str], path: str, time: str = "t") -> str:
    """The acceleration column of a record when ``--column`` is not given.

    ``seat_acc`` (qcar's unweighted seat acceleration) when present, else the
    only column other than ``time`` that :func:`is_acceleration`; anything
    else needs ``--column``. Raises :class:`UsageError` naming the columns.
    """
    others = [c for c in columns if c != time]
    if not others:
        raise UsageError(f"{path} has no acceleration column after '{time}'")
    if "seat_acc" in others:
        return "seat_acc"
    acc = [c for c in others if is_acceleration(c)]
    if len(acc) == 1:
        return acc[0]
    which = (f"several columns look like accelerations ({', '.join(map(str, acc))})" if acc
             else f"no column is clearly an acceleration (columns: {', '.join(map(str, others))})")
    raise UsageError(f"{path}: {which}; name the acceleration column (m/s^2) with --column")


#: A field written with a decimal comma: ``0,5``, ``-1,25e-3``.
_DECIMAL_COMMA = r"^\s*[-+]?(\d+,\d*|,\d+)([eE][-+]?\d+)?\s*$"


def delimiter(path: str) -> str:
    """The field separator of a CSV record, ``','``, ``';'`` or tab, from its header line.

    ``;`` or tab wins when the header has it (the usual separators where a
    comma is the decimal mark). Raises :class:`UsageError` when the first rows
    are written with a decimal comma, which qcar does not read.
    """
    import re

    with open(path, encoding="utf-8", errors="replace", newline="") as fh:
        head = [fh.readline() for _ in range(6)]
    header = head[0].strip("\r\n")
    rows = [r.strip("\r\n") for r in head[1:] if r.strip()]
    sep = next((d for d in (";", "\t") if d in header), ",")
    if sep != ",":
        for r in rows:
            for cell in r.split(sep):
                if re.match(_DECIMAL_COMMA, cell):
                    raise UsageError(f"{path} writes decimals with a comma (e.g. '{cell.strip()}'); "
                                     "qcar reads a decimal point: write 0.5, not 0,5")
    else:
        width = header.count(",") + 1
        wide = [r for r in rows if r.count(",") + 1 > width]
        if wide:
            raise UsageError(f"{path}: a row has {wide[0].count(',') + 1} fields and the header {width}, "
                             "as a decimal comma gives ('0,5' for 0.5); qcar reads a decimal point: "
                             "write 0.5, or separate the fields with ';'")
    return sep


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``qcar comfort``."""
    p.add_argument("file", metavar="FILE.csv",
                   help="CSV with a time column (s) and acceleration (m/s^2); ',', ';' or tab separated")
    p.add_argument("--column", metavar="NAME", default=None,
                   help="acceleration column, m/s^2 (default: seat_acc, else the one column named "
                        "as an acceleration)")
    p.add_argument("--time-column", metavar="NAME", default=None,
                   help="time column, s (default: the one column named t, time, time_s or t_s, "
                        "in any case)")
    p.add_argument("--weighting", choices=("wk", "wd"), default="wk",
                   help="wk: vertical, seated (default); wd: horizontal")
    p.add_argument("--json", action="store_true", help="print the metrics as JSON")


def read_record(path: str, column: str | None, time_column: str | None = None,
                weighting: str = "wk"):
    """Time step (s), acceleration samples (m/s^2) and the column name.

    Checks the record's size with the weighting's zero padding
    (:func:`qcar.models.weighting.fft_length`) against the simulator's
    :data:`~qcar.models.scenario.MAX_SAMPLES` before anything is weighted.
    """
    from pathlib import Path

    import numpy as np
    import pandas as pd
    from qcar.models import weighting as wt
    from qcar.models.scenario import MAX_SAMPLES

    if not Path(path).is_file():
        raise UsageError(f"no such file: {path}")
    sep = delimiter(path)
    try:
        df = pd.read_csv(path, sep=sep)
    except Exception as exc:  # pandas raises several types for malformed CSV
        raise UsageError(f"cannot read {path} as CSV: {str(exc).splitlines()[0]}") from None
    columns = list(df.columns)
    tname = choose_time(columns, path, time_column)
    if column is None:
        column = choose_column(columns, path, tname)
    elif column not in df.columns:
        raise UsageError(f"{path} has no column '{column}' (columns: {', '.join(map(str, df.columns))})")
    if column == tname:
        raise UsageError(f"{path}: '{column}' is the time column; name the acceleration column with --column")
    try:
        t = df[tname].to_numpy(dtype=float)
        a = df[column].to_numpy(dtype=float)
    except ValueError:
        text = " ".join(df[[tname, column]].astype(str).to_numpy().ravel()[:1000])
        if "," in text:
            raise UsageError(f"{path} writes decimals with a comma; qcar reads a decimal point: "
                             "write 0.5, not 0,5") from None
        raise UsageError(f"columns {tname} and {column} of {path} must be numeric") from None
    if t.size < 3:
        raise UsageError(f"{path} needs at least 3 samples")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(a))):
        raise UsageError(f"{path}: {tname} and {column} must be finite numbers (found NaN or inf)")
    steps = np.diff(t)
    dt = float(np.mean(steps))
    if dt <= 0 or np.max(np.abs(steps - dt)) > 1e-6 * dt + 1e-12:
        raise UsageError(f"{path}: time step is not uniform (min {steps.min():g} s, max {steps.max():g} s)")
    need = wt.fft_length(t.size, dt, weighting)
    if need > MAX_SAMPLES:
        raise UsageError(f"{path}: {t.size:,} samples at dt = {dt:g} s and the weighting's "
                         f"{wt.pad_seconds(weighting):.3g} s of zero padding make {need:.3g} samples "
                         f"(about {need * 16 / 2 ** 30:.3g} GiB of spectrum); at most {MAX_SAMPLES:,}: "
                         "resample the record coarser")
    return dt, a, column


def run(args: argparse.Namespace) -> int:
    """Run ``qcar comfort``."""
    import sys

    from qcar.models import comfort, validity, weighting

    dt, acc, column = read_record(args.file, args.column, args.time_column, args.weighting)
    note = weighting.nyquist_note(dt)
    # every figure from t = 0; how much the filter's start matters is a warning, not a skip
    res, start = comfort.assess(acc, dt, args.weighting)
    findings = validity.weighting_band(dt) + start
    res = {"column": column, "weighting": args.weighting, "dt": dt, "duration": dt * (acc.size - 1),
           "unweighted_rms": float(comfort.rms(acc, dt)), **res}
    if note:
        res["sampling_note"] = note
    res["warnings"] = validity.records(findings)
    from .simulate import number, require_finite

    require_finite({"seat": {k: res[k] for k in ("wrms", "vdv", "mtvv", "crest_factor")},
                    "record": {"unweighted_rms": res["unweighted_rms"]}})
    for line in validity.lines(findings):
        print(f"qcar comfort: {line}", file=sys.stderr)
    if args.json:
        print(f"qcar comfort: column {column} (m/s^2) of {args.file}", file=sys.stderr)
        from ..outputs.output import clean

        print(json.dumps(clean(res), indent=2))
        return 0
    print(f"{args.file}: column {column}, {acc.size} samples at {1 / dt:g} Hz, "
          f"weighting {args.weighting.capitalize()} (ISO 2631-1)")
    for key, unit in (("wrms", "m/s^2"), ("vdv", "m/s^1.75"), ("mtvv", "m/s^2"),
                      ("crest_factor", "-"), ("unweighted_rms", "m/s^2")):
        v = res[key]
        print(f"  {key:<16s} {number(v):>10s} {unit}")
    print(f"  {'comfort':<16s} {res['comfort'] or 'n/a'}")
    for k in ("note", "mtvv_note"):
        if k in res:
            print(f"  note: {res[k]}")
    return 0
