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

from .. import __version__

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


#: Suffixes of the hidden siblings of a result folder ``NAME``: ``.NAME.qcar-lock`` (held
#: with ``flock`` while a run owns NAME; it lists, one a line, the staging folders the run
#: made) and ``.NAME.qcar-stage-XXXXXXXX`` (files being written; the old folder parks there
#: after an ``--overwrite`` swap).
LOCK_SUFFIX = ".qcar-lock"
STAGE_TAG = ".qcar-stage-"
#: The longest hidden sibling qcar adds to ``NAME``, ``.NAME.qcar-stage-XXXXXXXX-old``, must
#: fit in a file name (255 bytes on every common file system).
_SIBLING_EXTRA = len(".") + len(STAGE_TAG) + 8 + len("-old")
_NAME_MAX = 255
#: The longest path the kernel takes (Linux's PATH_MAX, the terminating NUL included).
_PATH_MAX = 4096


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def follow_umask(path: Path, directory: bool = False) -> None:
    """Give ``path`` the permissions a plain ``open``/``mkdir`` would (``tempfile``
    makes 0600 files and 0700 folders; colleagues must be able to read results)."""
    os.chmod(path, (0o777 if directory else 0o666) & ~_umask())


def _usage(msg: str):
    from ..formulation.errors import UsageError

    return UsageError(msg)


def _nearest_existing(path: Path) -> Path:
    p = path
    while not os.path.lexists(p):
        if p.parent == p:
            break
        p = p.parent
    return p


def check_out(target: str | os.PathLike, overwrite: bool = True, option: str = "--out",
              inputs: tuple[str | os.PathLike, ...] = ()) -> Path:
    """Check an output folder before any work; return it as a Path.

    :class:`UsageError` (exit 2) if ``target`` is empty or ends in ``.``/``..``/``/``,
    takes the name of qcar's own hidden siblings (``*.qcar-stage-*``, ``*.qcar-lock``) or
    a name too long for them, is a symbolic link (``--overwrite`` would replace the link,
    not the folder), exists and is not a folder, is a mount point (it cannot be renamed),
    lies under a file, cannot be created or written, or (unless ``overwrite``) is a
    folder that is not empty; with ``overwrite``, a folder that must never be replaced
    whole, or that holds one of the run's ``inputs`` (files it reads: ``--config``,
    ``--start``, a ``csv:`` road ...), which the swap would delete.
    """
    if not str(target).strip():
        raise _usage(f"{option} must name a folder, got ''")
    path = Path(target)
    if path.name in ("", ".", ".."):  # replaced whole on --overwrite: it must be a named folder
        raise _usage(f"{option} must name a folder of its own, got '{target}'")
    if STAGE_TAG in path.name or path.name.endswith(LOCK_SUFFIX):
        raise _usage(f"{option} {path}: names with '{STAGE_TAG}' or ending in '{LOCK_SUFFIX}' are "
                     "qcar's own hidden folders; choose another name")
    size = len(os.fsencode(path.name))
    if size > _NAME_MAX - _SIBLING_EXTRA:
        raise _usage(f"{option} {path.name[:40]}...: the name is {size} bytes long, at most "
                     f"{_NAME_MAX - _SIBLING_EXTRA} (qcar adds hidden siblings "
                     f".NAME{STAGE_TAG}XXXXXXXX-old beside it)")
    full = len(os.fsencode(os.path.abspath(path))) + _SIBLING_EXTRA
    if full >= _PATH_MAX:
        raise _usage(f"{option} {str(path)[:40]}...: the path is {full - _SIBLING_EXTRA} bytes long, at most "
                     f"{_PATH_MAX - 1 - _SIBLING_EXTRA} with qcar's hidden siblings beside it")
    try:
        return _check_folder(path, target, overwrite, option, inputs)
    except OSError as exc:  # a path the file system refuses (a loop of links, a component too long...)
        raise _usage(f"{option} {str(path)[:80]}: {exc.strerror or exc}") from None


def _check_replaceable(path: Path, option: str, inputs=()) -> None:
    """:class:`UsageError` for a folder that ``--overwrite`` must never replace whole (and
    delete): the root or a folder directly in it (``/tmp``, ``/home``), a shared folder
    (sticky bit, as ``/tmp``), the working folder or the home folder or one that holds
    them. ``qcar simulate --out /tmp --overwrite`` replaced /tmp and deleted its files."""
    import stat

    real = Path(os.path.realpath(path))
    why = None
    if real.parent == real or real.parent == Path(real.anchor):
        why = "a top-level folder"
    elif os.stat(real).st_mode & stat.S_ISVTX:
        why = "a shared folder (its sticky bit is set, as /tmp's)"
    else:
        for name, there in (("working folder", os.getcwd()), ("home folder", os.path.expanduser("~"))):
            there = Path(os.path.realpath(there))
            if there == real or real in there.parents:
                why = f"the {name}" if there == real else f"a folder that holds the {name} ({there})"
                break
    if why:
        raise _usage(f"{option} {path} is {why}; --overwrite replaces a folder whole and deletes "
                     "the old one, so it replaces only a result folder: give a folder of its own")
    for f in inputs:  # a file the run reads, inside the folder the swap deletes
        if real in Path(os.path.realpath(f)).parents:
            raise _usage(f"{option} {path} holds {f}, an input of this run; --overwrite replaces the "
                         "folder whole and would delete it: copy it elsewhere or give another folder")


def _check_folder(path: Path, target, overwrite: bool, option: str, inputs=()) -> Path:
    """The checks of :func:`check_out` that ask the file system."""
    if path.is_symlink():
        raise _usage(f"{option} {path} is a symbolic link (to {os.readlink(path)}); give the "
                     "folder itself")
    if path.exists() and not path.is_dir():
        raise _usage(f"{option} {path} exists and is not a folder")
    if path.is_dir() and os.path.ismount(path):
        raise _usage(f"{option} {path} is a mount point, which cannot be replaced; use a folder "
                     "inside it")
    if path.is_dir() and not overwrite and any(path.iterdir()):
        raise _usage(f"{option} {path} is not empty; use --overwrite to replace it "
                     f"(or another {option})")
    if path.is_dir() and overwrite and any(path.iterdir()):
        _check_replaceable(path, option, inputs)
    base = _nearest_existing(path.absolute().parent)
    if not base.is_dir():
        raise _usage(f"{option} {path}: {base} is not a folder")
    if not os.access(base, os.W_OK | os.X_OK):
        raise _usage(f"{option} {path}: folder {base} is not writable")
    return path


def _try_lock(path: Path) -> tuple[int | None, bool]:
    """``(fd, busy)``: ``fd`` holds the ``flock`` of the lock file ``path`` (None if it is
    gone or cannot be opened); ``busy`` is True when another run holds it."""
    import fcntl

    try:
        fd = os.open(path, os.O_RDWR)
    except OSError:
        return None, False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        return None, True
    except OSError:
        os.close(fd)
        return None, False
    return fd, False


def _recorded_stages(fd: int) -> set[str]:
    """The staging folders listed in an open lock file (its lines that name one; the
    others say which process holds it)."""
    size = os.fstat(fd).st_size
    return {n for n in os.fsdecode(os.pread(fd, size, 0)).splitlines() if n.startswith(".")}


def _holder(lock: Path) -> str:
    """``lock`` and the process that holds it, for a message: ``locked by PATH, pid N``."""
    try:
        pids = [ln.split()[1] for ln in lock.read_text(errors="replace").splitlines()
                if ln.startswith("pid ") and len(ln.split()) == 2]
    except OSError:
        pids = []
    return f"locked by {lock}" + (f", pid {pids[-1]}" if pids else "")


class FolderLock:
    """Exclusive ``flock`` on ``.NAME.qcar-lock`` beside the folder ``NAME``.

    A second run on the same folder gets :class:`UsageError` ("in use"), and so
    does a lock file that cannot be created (``/proc/x``). The kernel drops the
    lock when the process dies (kill -9 included); the lock file is removed on
    :meth:`release`. The file lists the staging folders the run made
    (:meth:`record`): that list is what proves a hidden folder to be qcar's.
    """

    def __init__(self, target: Path) -> None:
        import fcntl

        self.target = target
        self.path = target.parent / f".{target.name}{LOCK_SUFFIX}"
        self.fd: int | None = None
        while True:
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o666)
            except OSError as exc:
                raise _usage(f"--out {target}: cannot create its lock file {self.path}: "
                             f"{exc.strerror}") from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                raise _usage(f"{target} is in use by another qcar run ({_holder(self.path)}); "
                             "wait for it or use another --out") from None
            try:  # the holder before us may have unlinked the file: lock the live one
                same = os.stat(self.path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                self.fd = fd
                os.lseek(fd, 0, os.SEEK_END)
                os.write(fd, f"pid {os.getpid()}\n".encode())  # named in a second run's message
                return
            os.close(fd)

    def record(self, stage: Path) -> None:
        """Note ``stage`` (a sibling of the folder) as this run's staging folder, before
        it is made: a run killed at any moment leaves no stage that is not on record."""
        assert self.fd is not None
        os.lseek(self.fd, 0, os.SEEK_END)
        os.write(self.fd, os.fsencode(stage.name) + b"\n")

    def recorded(self) -> set[str]:
        """The staging folders on record (this run's and those of killed runs before it)."""
        assert self.fd is not None
        return _recorded_stages(self.fd)

    def forget(self, keep: set[str] = frozenset()) -> None:
        """Keep only ``keep`` on record."""
        assert self.fd is not None
        os.ftruncate(self.fd, 0)
        os.lseek(self.fd, 0, os.SEEK_SET)
        os.write(self.fd, f"pid {os.getpid()}\n".encode())
        for name in sorted(keep):
            self.record(self.target.parent / name)

    def release(self, unlink: bool = True) -> None:
        """Remove the lock file (unless ``unlink`` is False: a stage it lists is still
        there, for the next run to clean) and drop the lock."""
        if self.fd is None:
            return
        try:
            if unlink:
                self.path.unlink(missing_ok=True)
        finally:
            os.close(self.fd)
            self.fd = None


def clean_stale(parent: Path, own: FolderLock | None = None) -> list[Path]:
    """Remove staging folders in ``parent`` left by killed runs; return them.

    Only folders that are on record in their lock file (:meth:`FolderLock.record`)
    are qcar's: a user's ``.notes.qcar-stage-keep`` is never touched. Such a
    folder is stale when nobody holds its lock (every run holds it while it
    stages); those on record in ``own``, the lock the caller holds, are stale by
    definition.
    """
    removed: list[Path] = []
    try:
        entries = sorted(parent.iterdir())
    except OSError:
        return removed
    mine = own.recorded() if own is not None else set()
    for e in entries:
        name = e.name
        if not (name.startswith(".") and STAGE_TAG in name) or e.is_symlink() or not e.is_dir():
            continue
        if name in mine:
            shutil.rmtree(e, ignore_errors=True)
            removed.append(e)
            continue
        owner = name[1:name.rindex(STAGE_TAG)]
        if own is not None and owner == own.target.name:
            continue  # not on our record: not a stage of ours
        fd, _ = _try_lock(parent / f".{owner}{LOCK_SUFFIX}")
        if fd is None:  # a live run's, or no lock file to prove it is qcar's
            continue
        try:
            if name in _recorded_stages(fd):
                shutil.rmtree(e, ignore_errors=True)
                removed.append(e)
        finally:
            os.close(fd)
    if own is not None:
        own.forget({n for n in mine if os.path.lexists(parent / n)})
    return removed


def _check_ancestors(target: Path) -> None:
    """:class:`UsageError` if a folder above ``target`` is locked by a live run: that run
    may replace its folder whole (``--overwrite``), this one with it."""
    real = Path(os.path.realpath(target))
    for p in real.parents:
        if p.parent == p:
            break
        lock = p.parent / f".{p.name}{LOCK_SUFFIX}"
        if not os.path.lexists(lock):
            continue
        fd, busy = _try_lock(lock)
        if fd is not None:
            os.close(fd)
        if busy:
            raise _usage(f"--out {target} lies inside {p}, which another qcar run is writing "
                         f"({_holder(lock)}); wait for it or use another --out")


def _hold_nested(target: Path) -> list[int]:
    """Lock every qcar lock file below ``target`` (held until the run ends, so that no
    run starts in a folder this one will replace); :class:`UsageError` naming the run
    folder if a live run holds one."""
    held: list[int] = []
    if target.is_symlink() or not target.is_dir():
        return held
    try:
        for root, _, files in os.walk(target):
            for f in files:
                if not (f.startswith(".") and f.endswith(LOCK_SUFFIX)):
                    continue
                lock = Path(root) / f
                fd, busy = _try_lock(lock)
                if busy:
                    inner = Path(root) / f[1:-len(LOCK_SUFFIX)]
                    raise _usage(f"--out {target}: {inner} inside it is in use by another qcar run "
                                 f"({_holder(lock)}); wait for it or use another --out")
                if fd is not None:
                    held.append(fd)
    except BaseException:
        for fd in held:
            os.close(fd)
        raise
    return held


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


def replace_folder(stage: Path, target: Path, record: Callable[[Path], None] | None = None) -> None:
    """Put the complete folder ``stage`` at ``target``, replacing (never merging
    into) what is there; the old folder ends up at ``stage`` and is removed.
    ``record`` notes the name the old folder parks under when the system cannot
    swap atomically (:meth:`FolderLock.record`)."""
    import signal

    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
    try:
        if not os.path.lexists(target):
            os.rename(stage, target)
            return
        if not _exchange(stage, target):
            parked = stage.with_name(stage.name + "-old")
            if record is not None:
                record(parked)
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
    second run on it is an error), refused if a folder above it or a run folder
    inside it is locked by a live run (the inner locks are then held, so that no
    run starts inside a folder this one replaces), stale staging folders of killed
    runs in its parent are removed, and the real operations are tried (a staging
    folder is made and renamed; a study's folder is written to, with
    :meth:`probe_in_place`), so that an unwritable place is bad input before
    any solve. Files go to the staging folder; :meth:`commit` puts the
    complete folder in place in one rename (an existing folder is swapped out
    atomically and deleted). Leaving the
    ``with`` block without a commit removes the staging folder (and any
    parent folders it created), so a failed or interrupted run leaves nothing.

    With ``stage=False`` (studies, which write in place so that a killed run
    can be resumed) nothing is staged until :meth:`begin_stage`; the lock, the
    checks and the clean-up are the same.
    """

    def __init__(self, target: str | os.PathLike, overwrite: bool = False, stage: bool = True,
                 inputs: tuple[str | os.PathLike, ...] = ()) -> None:
        self.target = check_out(target, overwrite, inputs=inputs)
        self._made = missing_parents(self.target)
        self.lock: FolderLock | None = None
        self.stage: Path | None = None
        self.committed = False
        self._held: list[int] = []
        try:
            try:
                self.target.parent.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise _usage(f"--out {self.target}: cannot create {exc.filename or self.target.parent}: "
                             f"{exc.strerror}") from None
            for d in self._made:
                follow_umask(d, directory=True)
            self.lock = FolderLock(self.target)
            check_out(self.target, overwrite, inputs=inputs)  # again, now that we own it
            _check_ancestors(self.target)
            self._held = _hold_nested(self.target)
            clean_stale(self.target.parent, own=self.lock)
            self._probe(stage)
        except BaseException:
            self.close()
            raise

    def _probe(self, keep: bool) -> None:
        """Try the operations of the run on the real folder: make a staging folder (kept if
        ``keep``) and rename it within the parent, as the commit will (a study that writes
        in place also calls :meth:`probe_in_place`). :class:`UsageError` if the system
        refuses."""
        try:
            stage = self.begin_stage()
            parked = stage.with_name(stage.name + "-old")
            self.lock.record(parked)
            os.rename(stage, parked)
            os.rename(parked, stage)
            if not keep:
                os.rmdir(stage)
                self.stage = None
        except OSError as exc:
            where = exc.filename or self.target.parent
            raise _usage(f"--out {self.target} cannot be written: {exc.strerror} ({where})") from None

    def probe_in_place(self) -> None:
        """For a run that writes into the folder itself (a study, ``stage=False``): try
        writing a file there; :class:`UsageError` if the system refuses."""
        if not self.target.is_dir():
            return  # made by the run, in a parent folder already tried
        try:
            fd, probe = tempfile.mkstemp(prefix=".qcar-probe-", dir=self.target)
            os.close(fd)
            os.unlink(probe)
        except OSError as exc:
            raise _usage(f"--out {self.target} cannot be written: {exc.strerror}") from None

    def begin_stage(self) -> Path:
        """Make the hidden staging folder (the user's umask applies) and return it."""
        import secrets

        assert self.lock is not None
        while True:
            stage = self.target.parent / f".{self.target.name}{STAGE_TAG}{secrets.token_hex(4)}"
            self.lock.record(stage)  # first: no stage of a killed run is off the record
            try:
                os.mkdir(stage)
                break
            except FileExistsError:
                continue
        self.stage = stage
        follow_umask(stage, directory=True)
        return stage

    def path(self, name: str) -> Path:
        """Where to write ``name``: in the staging folder, if any, else in the target."""
        return (self.stage or self.target) / name

    def commit(self, last: Callable[[], None] | None = None) -> Path:
        """Put the staged folder in place of the target: from then on the run has
        succeeded, and a Ctrl-C that arrives later changes nothing.

        ``last`` writes the file that completes the result in place (a study's
        ``study.json`` with status ``complete``, which is its commit when it has no
        staging folder). SIGINT is held off from the last check for an interrupt to
        the end of the commit; :func:`optimizer.execution.process.committed` is called inside.
        A folder that vanished (its parent deleted by another program) fails with
        :class:`SolverFailure` (exit 1): the result is not there.
        """
        import signal

        from ..execution.process import check_interrupt, committed
        from ..formulation.errors import SolverFailure

        check_interrupt()  # an interrupted run commits nothing
        old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
        try:
            check_interrupt()  # one that arrived just before the block
            try:
                if last is not None:
                    last()
                if self.stage is not None:
                    replace_folder(self.stage, self.target, self.lock.record if self.lock else None)
                elif not os.path.isdir(self.target):
                    raise FileNotFoundError(2, "No such file or directory", str(self.target))
            except OSError as exc:
                gone = not os.path.isdir(self.target.parent)
                raise SolverFailure(f"the result could not be put in place at {self.target}: "
                                    + (f"its folder {self.target.parent} no longer exists" if gone
                                       else f"{exc.strerror} ({exc.filename})")) from None
            self.committed = True
            committed()
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)
        return self.target

    def close(self) -> None:
        """Remove the staging folder (if not committed) and release the locks."""
        if self.stage is not None and not self.committed:
            shutil.rmtree(self.stage, ignore_errors=True)
        for fd in self._held:
            os.close(fd)
        self._held = []
        if self.lock is not None and self.lock.fd is not None:
            left = any(os.path.lexists(self.target.parent / n) for n in self.lock.recorded())
            self.lock.release(unlink=not left)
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
