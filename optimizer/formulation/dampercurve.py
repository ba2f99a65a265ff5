"""The measured damper curve: a CSV file read into the table ``damper_curve`` (velocities, forces).

The file is what a damper dyno gives: a header ``velocity,force`` then one row per point,
velocity in m/s (extension positive, rebound), force in N (the damper force in
``f_susp``'s sign: positive in rebound). Lines starting with ``#`` are comments. This module
only reads the file (one-line :class:`UsageError` naming it, before any work); the table's
rules (monotone, through ``(0, curve_offset)``) are checked with the other parameters by
:func:`models.parameters.validate_nonlinear`.

Three front ends name a file: ``--damper-curve FILE`` (relative to the working folder),
``[damper] curve = "FILE"`` in a TOML file (relative to that TOML file) and the API's
``damper_curve`` (a file path or the pair ``(velocities, forces)``).
"""
from __future__ import annotations

import csv
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from .errors import UsageError

#: The header of a damper-curve CSV (m/s, N).
HEADER = ("velocity", "force")
#: Keys of a TOML file's ``[damper]`` table.
DAMPER_KEYS = ("curve",)
#: At most this many points (a dyno table has tens; the file is read whole, before any work).
MAX_POINTS = 10_000
MAX_BYTES = 1_000_000


class Table(tuple):
    """A damper table read from a file: the pair ``(velocities, forces)`` with its ``path``, so
    that a command can name the file among its inputs (``--overwrite`` never deletes it)."""

    path: Path

    def __new__(cls, vs: list[float], fs: list[float], path: Path) -> Table:
        """The pair ``(vs, fs)`` read from ``path``."""
        out = super().__new__(cls, (vs, fs))
        out.path = path
        return out


def source(params: Mapping[str, Any]) -> str | None:
    """The file the damper table of ``params`` was read from (None: no table, or one given
    as numbers)."""
    table = params.get("damper_curve")
    return str(table.path) if isinstance(table, Table) else None


def read(path: str | Path) -> Table:
    """The table of the CSV ``path``: ``(velocities m/s, forces N)``.

    Raises
    ------
    UsageError
        The file is missing, unreadable, empty, without the ``velocity,force`` header, has a
        row that is not two numbers or a number that is not finite, or fewer than two points.
    """
    from .spec import regular_file

    p = Path(path)
    st = regular_file(p, "damper curve file (CSV velocity,force)")  # missing, a folder, a FIFO
    if st.st_size > MAX_BYTES:
        raise UsageError(f"{p}: {st.st_size:,} bytes; a damper curve is at most {MAX_BYTES:,} bytes")
    try:
        with open(p, newline="", encoding="utf-8") as fh:
            lines = [(n, line) for n, line in enumerate(fh, 1)
                     if line.strip() and not line.lstrip().startswith("#")]
    except UnicodeDecodeError:
        raise UsageError(f"damper curve {p}: not UTF-8 text (a CSV velocity,force)") from None
    except OSError as exc:
        raise UsageError(f"damper curve {p}: cannot read: {exc.strerror or exc}") from None
    if not lines:
        raise UsageError(f"damper curve {p}: the file is empty; it needs a header velocity,force "
                         "(m/s, N) and at least two rows")
    header = next(csv.reader([lines[0][1]]))
    if tuple(c.strip().lower() for c in header) != HEADER:
        raise UsageError(f"damper curve {p}: the first line must be the header velocity,force "
                         f"(m/s, N), got {lines[0][1].strip()[:60]!r}")
    if len(lines) - 1 > MAX_POINTS:
        raise UsageError(f"damper curve {p}: {len(lines) - 1} rows; at most {MAX_POINTS}")
    vs: list[float] = []
    fs: list[float] = []
    for n, line in lines[1:]:
        row = next(csv.reader([line]))
        if len(row) != 2:
            raise UsageError(f"damper curve {p}, line {n}: expected two values velocity,force, "
                             f"got {len(row)}")
        vals = []
        for what, cell in zip(HEADER, row):
            try:
                v = float(cell)
            except ValueError:
                raise UsageError(f"damper curve {p}, line {n}: {what} is not a number: "
                                 f"{cell.strip()[:40]!r}") from None
            if not math.isfinite(v):
                raise UsageError(f"damper curve {p}, line {n}: {what} must be finite, got {cell.strip()}")
            vals.append(v)
        vs.append(vals[0])
        fs.append(vals[1])
    if len(vs) < 2:
        raise UsageError(f"damper curve {p}: needs at least two rows velocity,force, got {len(vs)}")
    return Table(vs, fs, p)


def from_table(table: Any, base: Path | None, where: str) -> Table:
    """A TOML file's ``[damper]`` table: the table of its curve file.

    ``curve`` is relative to ``base`` (the TOML file's folder); ``where`` names the TOML file.
    """
    if not isinstance(table, Mapping):
        raise UsageError(f"{where}: [damper] must be a table with curve = \"FILE.csv\"")
    for k in table:
        if k not in DAMPER_KEYS:
            raise UsageError(f"{where}: unknown key '{k}' in [damper] (known: {', '.join(DAMPER_KEYS)})")
    if "curve" not in table:
        raise UsageError(f"{where}: [damper] needs curve = \"FILE.csv\" (velocity,force in m/s, N)")
    name = table["curve"]
    if not isinstance(name, str) or not name.strip():
        raise UsageError(f"{where}: [damper] curve must be a file name (a string), got {name!r}")
    path = Path(name)
    if base is not None and not path.is_absolute():
        path = base / path
    return read(path)
