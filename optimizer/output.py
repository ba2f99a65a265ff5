"""Writing results: atomic files, output folders and provenance records."""
from __future__ import annotations

import json
import math
import os
import platform
import shutil
import tempfile
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from . import __version__

#: Distributions whose versions every result records (JSON key = import name).
_DISTRIBUTIONS = ("numpy", "scipy", "pandas", "casadi", "matplotlib")


def versions() -> dict[str, str]:
    """Versions of Python, qcar and the numerical libraries in use.

    Read from the installed distributions' metadata (``importlib.metadata``),
    not by importing them: importing pandas and matplotlib only for their
    version strings cost 0.2 s per run. A library that is not installed is
    left out.
    """
    from importlib import metadata

    out = {"qcar": __version__, "python": platform.python_version()}
    for name in _DISTRIBUTIONS:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
    return out


def csv_text(columns: Mapping[str, Any], float_format: str = "%.10g") -> str:
    """A CSV table of equal-length numeric columns: a header line, then one row per sample.

    The bytes equal pandas' ``DataFrame(columns).to_csv(index=False,
    float_format=float_format)`` (NaN is an empty field, as
    pandas writes NaN; infinities are ``inf``), written by numpy in a third of the time and without
    importing pandas.
    """
    import io

    import numpy as np

    names = list(columns)
    table = np.column_stack([np.asarray(columns[c], dtype=float) for c in names])
    buf = io.StringIO()
    buf.write(",".join(names) + "\n")
    if not np.isnan(table).any():
        np.savetxt(buf, table, fmt=float_format, delimiter=",")
    else:
        for row in table:
            buf.write(",".join("" if v != v else float_format % v for v in row) + "\n")
    return buf.getvalue()


def clean(obj: Any) -> Any:
    """JSON-safe copy: NumPy scalars to Python, non-finite floats to None."""
    if isinstance(obj, Mapping):
        return {str(k): clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [clean(v) for v in obj]
    if hasattr(obj, "tolist"):
        return clean(obj.tolist())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def json_text(doc: Mapping[str, Any]) -> str:
    """Deterministic JSON text (sorted keys are not used: sections keep order)."""
    return json.dumps(clean(doc), indent=2, allow_nan=False) + "\n"


def write_atomic(path: Path, writer: Callable[[Path], None]) -> None:
    """Call ``writer(tmp)`` on a temporary file beside ``path``, then rename."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        follow_umask(Path(tmp))
        writer(Path(tmp))
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically."""
    write_atomic(path, lambda p: p.write_text(text))


def write_json(path: Path, doc: Mapping[str, Any]) -> None:
    """Write ``doc`` as JSON atomically."""
    write_text(path, json_text(doc))


def default_out(command: str, root: str = "results") -> Path:
    """A new folder name under ``results/``: ``<command>-<UTC time>[-n]``."""
    stamp = time.strftime("%Y%m%d-%H%M%S", time.gmtime())
    base = Path(root) / f"{command}-{stamp}"
    path, n = base, 1
    while path.exists():
        n += 1
        path = Path(f"{base}-{n}")
    return path


#: Suffixes of the hidden siblings of a result folder ``NAME``: ``.NAME.qcar-lock``
#: (held with ``flock`` while a run owns NAME) and ``.NAME.qcar-stage-XXXX`` (files
#: being written; the old folder parks there after an ``--overwrite`` swap).
LOCK_SUFFIX = ".qcar-lock"
STAGE_TAG = ".qcar-stage-"


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def follow_umask(path: Path, directory: bool = False) -> None:
    """Give ``path`` the permissions a plain ``open``/``mkdir`` would (``tempfile``
    makes 0600 files and 0700 folders; colleagues must be able to read results)."""
    os.chmod(path, (0o777 if directory else 0o666) & ~_umask())


def _usage(msg: str):
    from .errors import UsageError

    return UsageError(msg)


def _nearest_existing(path: Path) -> Path:
    p = path
    while not os.path.lexists(p):
        if p.parent == p:
            break
        p = p.parent
    return p


def check_out(target: str | os.PathLike, overwrite: bool = True, option: str = "--out") -> Path:
    """Check an output folder before any work; return it as a Path.

    :class:`UsageError` (exit 2) if ``target`` is empty or ends in ``.``/``..``/``/``,
    exists and is not a folder, lies under a file, cannot be created or written, or (unless
    ``overwrite``) is a folder that is not empty.
    """
    if not str(target).strip():
        raise _usage(f"{option} must name a folder, got ''")
    path = Path(target)
    if path.name in ("", ".", ".."):  # replaced whole on --overwrite: it must be a named folder
        raise _usage(f"{option} must name a folder of its own, got '{target}'")
    if path.exists() and not path.is_dir():
        raise _usage(f"{option} {path} exists and is not a folder")
    if path.is_dir() and not overwrite and any(path.iterdir()):
        raise _usage(f"{option} {path} is not empty; use --overwrite to replace it "
                     f"(or another {option})")
    base = _nearest_existing(path.absolute().parent)
    if not base.is_dir():
        raise _usage(f"{option} {path}: {base} is not a folder")
    if not os.access(base, os.W_OK | os.X_OK):
        raise _usage(f"{option} {path}: folder {base} is not writable")
    return path


class FolderLock:
    """Exclusive ``flock`` on ``.NAME.qcar-lock`` beside the folder ``NAME``.

    A second run on the same folder gets :class:`UsageError` ("in use"). The
    kernel drops the lock when the process dies (kill -9 included); the lock
    file is removed on :meth:`release`.
    """

    def __init__(self, target: Path) -> None:
        import fcntl

        self.path = target.parent / f".{target.name}{LOCK_SUFFIX}"
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o666)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                raise _usage(f"{target} is in use by another qcar run (locked by {self.path}); "
                             "wait for it or use another --out") from None
            try:  # the holder before us may have unlinked the file: lock the live one
                same = os.stat(self.path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                self.fd: int | None = fd
                return
            os.close(fd)

    def release(self) -> None:
        """Remove the lock file and drop the lock."""
        if self.fd is None:
            return
        try:
            self.path.unlink(missing_ok=True)
        finally:
            os.close(self.fd)
            self.fd = None


def clean_stale(parent: Path, own: str | None = None) -> list[Path]:
    """Remove staging folders in ``parent`` left by killed runs; return them.

    A staging folder ``.NAME.qcar-stage-*`` is stale when nobody holds NAME's
    lock (every run holds it while it stages); those of ``own``, the folder
    whose lock the caller holds, are stale by definition.
    """
    import fcntl

    removed = []
    try:
        entries = sorted(parent.iterdir())
    except OSError:
        return removed
    for e in entries:
        name = e.name
        if not (name.startswith(".") and STAGE_TAG in name and e.is_dir()):
            continue
        owner = name[1:name.rindex(STAGE_TAG)]
        if owner == own:
            shutil.rmtree(e, ignore_errors=True)
            removed.append(e)
            continue
        lock = parent / f".{owner}{LOCK_SUFFIX}"
        try:
            fd = os.open(lock, os.O_RDWR)
        except FileNotFoundError:
            fd = None
        except OSError:
            continue
        try:
            if fd is not None:
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                except BlockingIOError:
                    continue  # a live run: its staging folder is not stale
            shutil.rmtree(e, ignore_errors=True)
            removed.append(e)
        finally:
            if fd is not None:
                os.close(fd)
    return removed


def _exchange(a: Path, b: Path) -> bool:
    """Swap two folders atomically (Linux ``renameat2(RENAME_EXCHANGE)``); False if
    the system cannot."""
    import ctypes

    try:
        libc = ctypes.CDLL(None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return False
    at_fdcwd, rename_exchange = -100, 2
    if fn(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0:
        return True
    err = ctypes.get_errno()
    if err in (22, 38, 95):  # EINVAL, ENOSYS, EOPNOTSUPP: not supported here
        return False
    raise OSError(err, os.strerror(err), str(b))


def replace_folder(stage: Path, target: Path) -> None:
    """Put the complete folder ``stage`` at ``target``, replacing (never merging
    into) what is there; the old folder ends up at ``stage`` and is removed."""
    import signal

    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
    try:
        if not os.path.lexists(target):
            os.rename(stage, target)
            return
        if not _exchange(stage, target):
            parked = stage.with_name(stage.name + "-old")
            os.rename(target, parked)
            os.rename(stage, target)
            stage = parked
        shutil.rmtree(stage, ignore_errors=True)
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


class OutputDir:
    """A result folder that appears only when complete, and is never merged.

    On entry (before any work): ``target`` is checked (:func:`check_out`: a
    non-empty folder needs ``overwrite``), locked (:class:`FolderLock`: a
    second run on it is an error), stale staging folders of killed runs in
    its parent are removed, and a hidden staging folder is made. Files go
    there; :meth:`commit` puts the complete folder in place in one rename (an
    existing folder is swapped out atomically and deleted). Leaving the
    ``with`` block without a commit removes the staging folder (and any
    parent folders it created), so a failed or interrupted run leaves nothing.

    With ``stage=False`` (studies, which write in place so that a killed run
    can be resumed) nothing is staged until :meth:`begin_stage`; the lock and
    the clean-up are the same.
    """

    def __init__(self, target: str | os.PathLike, overwrite: bool = False, stage: bool = True) -> None:
        self.target = check_out(target, overwrite)
        self._made = missing_parents(self.target)
        self.target.parent.mkdir(parents=True, exist_ok=True)
        for d in self._made:
            follow_umask(d, directory=True)
        self.lock: FolderLock | None = None
        self.stage: Path | None = None
        self.committed = False
        try:
            self.lock = FolderLock(self.target)
            check_out(self.target, overwrite)  # again, now that we own it
            clean_stale(self.target.parent, own=self.target.name)
            if stage:
                self.begin_stage()
        except BaseException:
            self.close()
            raise

    def begin_stage(self) -> Path:
        """Make the hidden staging folder (the user's umask applies) and return it."""
        self.stage = Path(tempfile.mkdtemp(prefix=f".{self.target.name}{STAGE_TAG}",
                                           dir=self.target.parent))
        follow_umask(self.stage, directory=True)
        return self.stage

    def path(self, name: str) -> Path:
        """Where to write ``name``: in the staging folder, if any, else in the target."""
        return (self.stage or self.target) / name

    def commit(self) -> Path:
        """Put the staged folder in place of the target."""
        from .process import check_interrupt

        if self.stage is not None:
            check_interrupt()  # an interrupted run commits nothing
            replace_folder(self.stage, self.target)
        self.committed = True
        return self.target

    def close(self) -> None:
        """Remove the staging folder (if not committed) and release the lock."""
        if self.stage is not None and not self.committed:
            shutil.rmtree(self.stage, ignore_errors=True)
        if self.lock is not None:
            self.lock.release()
        if not os.path.lexists(self.target):
            for d in reversed(self._made):
                try:
                    d.rmdir()
                except OSError:
                    break

    def __enter__(self) -> OutputDir:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close()


def missing_parents(target: Path) -> list[Path]:
    """Folders above ``target`` that do not exist yet, outermost first."""
    out = []
    p = target.absolute().parent
    while not os.path.lexists(p):
        out.append(p)
        p = p.parent
    return out[::-1]
