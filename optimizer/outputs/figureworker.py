"""Figures off the critical path: worker processes that import matplotlib once and draw
a command's PNGs while the command simulates, solves and writes its other files.

A :class:`Pool` of :func:`workers` workers (one by default): :meth:`Pool.share` gives
worker ``k`` of ``n`` the figures ``k, k + n, ...`` of one job (see :func:`shared`).

The command line starts the worker (:func:`start`) first thing, before the command's
own imports, so that its start-up (a fresh interpreter, matplotlib's import, the fonts)
overlaps them. It is a fresh interpreter (``spawn``-like): it inherits no open file, font or lock of the
parent (the earlier forked rendering failed because fonts opened before ``fork`` shared
their file offsets). A command takes it with :func:`renderer`, hands it drawing jobs
(:meth:`Worker.submit`: a module-level function and plain, picklable arguments, the
paths inside the command's staging folder) and calls :meth:`Worker.wait` before it
commits. The reliability rules hold:

- **an interrupt commits nothing:** the worker runs in a session of its own (a
  terminal's Ctrl-C reaches the parent alone) and ignores SIGINT; the parent raises
  ``KeyboardInterrupt`` wherever it is, also while it waits for the worker, kills the
  worker (:meth:`Worker.close`) and only then removes its staging folder;
- **the worker dies with its parent** (``prctl(PR_SET_PDEATHSIG)`` on Linux, a watching
  thread elsewhere: :func:`optimizer.execution.process.die_with_parent`), and it ends
  when its pipe closes;
- **a failure is a failure:** a job that raises, or a worker that ends before it has
  answered, makes :meth:`Worker.wait` raise :class:`FigureFailure`, so the command ends
  in an error and commits nothing.

In-process callers (the Python API, tests that call ``cli.main(argv)``) get
:class:`Inline`, which draws at once in the caller's process, as before.
"""
from __future__ import annotations

import os
import queue
import sys
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

#: The commands whose figures the worker draws.
COMMANDS = ("simulate", "optimize")

_slot: dict[str, Any] = {"worker": None}


class FigureFailure(RuntimeError):
    """A figure could not be drawn (its job raised, or the worker ended before answering)."""


class Folder:
    """A picklable stand-in for an open output folder: ``path(name)`` inside ``root``."""

    def __init__(self, root: Path) -> None:
        self.root = Path(root)

    def path(self, name: str) -> Path:
        """Where to write ``name``."""
        return self.root / name


class Inline:
    """Draws every job at once, in this process (the API, in-process callers)."""

    def submit(self, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> None:
        """Run ``fn(*args, **kwargs)`` now."""
        fn(*args, **kwargs)

    def share(self, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> None:
        """Run ``fn(*args, **kwargs)`` now: all of its figures (``share=None``)."""
        fn(*args, **kwargs)

    def wait(self) -> None:
        """Nothing to wait for: every job ran in :meth:`submit`."""

    def close(self) -> None:
        """Nothing to end."""


class Worker:
    """One worker process that runs drawing jobs in order.

    A fresh interpreter (``python -c``, the ``spawn`` way, with its own pipes), not
    :mod:`multiprocessing`'s ``spawn``, which re-runs the parent's main script in the
    child: a user's script without the ``if __name__ == "__main__"`` guard would start
    its whole run again there.
    """

    def __init__(self) -> None:
        import subprocess
        from multiprocessing.connection import Connection

        down_r, down_w = os.pipe()  # parent -> worker: jobs
        up_r, up_w = os.pipe()  # worker -> parent: answers
        try:
            self._proc = subprocess.Popen(
                [sys.executable, "-c", _CHILD, str(down_r), str(up_w), str(os.getpid())],
                pass_fds=(down_r, up_w), stdin=subprocess.DEVNULL, close_fds=True,
                start_new_session=True)  # a terminal's Ctrl-C goes to the parent alone
        except BaseException:
            for fd in (down_r, down_w, up_r, up_w):
                os.close(fd)
            raise
        os.close(down_r)
        os.close(up_w)
        self._send = Connection(down_w, readable=False)
        self._recv = Connection(up_r, writable=False)
        self._pending: list[str] = []
        # a job (a simulation, about 0.6 MB) is larger than a pipe holds: a thread sends
        # them, so that the command goes on while the worker is still starting up
        self._jobs: queue.SimpleQueue = queue.SimpleQueue()
        self._unsent: str | None = None
        self._sender = threading.Thread(target=self._send_all, name="qcar-figure-jobs", daemon=True)
        self._sender.start()

    def _send_all(self) -> None:
        while True:
            job = self._jobs.get()
            if job is None:
                return
            try:
                self._send.send(job)
            except (OSError, EOFError, ValueError):  # the worker has ended: wait() says so
                return
            except Exception as exc:  # noqa: BLE001  (a job that cannot be sent, e.g. not picklable)
                self._unsent = f"{type(exc).__name__}: {' '.join(str(exc).split())}"
                self._send.close()  # the worker reads the end of its jobs and ends: wait() says why
                return

    @property
    def pid(self) -> int | None:
        """The worker's process id."""
        return self._proc.pid

    def submit(self, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> None:
        """Queue ``fn(*args, **kwargs)`` (a module-level function, picklable arguments)."""
        self._pending.append(getattr(fn, "__qualname__", repr(fn)))
        self._jobs.put((fn, args, kwargs))

    def wait(self) -> None:
        """Block until every queued job has run; :class:`FigureFailure` for the first that
        failed, or if the worker ended before answering."""
        while self._pending:
            name = self._pending[0]
            try:
                reply = self._recv.recv()
            except (EOFError, ConnectionError, OSError) as exc:
                if self._unsent is not None:
                    raise FigureFailure(f"{name} could not be sent to the figure worker: "
                                        f"{self._unsent}") from exc
                raise FigureFailure(f"the figure worker ended (exit {self._exit_code()}) before "
                                    f"{name} was drawn") from exc
            self._pending.pop(0)
            if reply is not None:
                raise FigureFailure(f"{name}: {reply}")

    def _exit_code(self) -> int | None:
        try:
            return self._proc.wait(timeout=1.0)
        except Exception:  # noqa: BLE001  (still running: no code to say)
            return None

    def close(self) -> None:
        """End the worker (at once if it still draws: its files are in a staging folder
        that the caller discards) and reap it."""
        try:
            if self._proc.poll() is None:
                self._proc.kill()
            self._proc.wait(timeout=5.0)
        finally:
            self._jobs.put(None)
            self._sender.join(timeout=5.0)  # its write fails at once: the reader has ended
            if not self._sender.is_alive() and not self._send.closed:
                self._send.close()
            self._recv.close()


class Pool:
    """Workers side by side: :meth:`share` gives each its share of one job's figures."""

    def __init__(self, n: int) -> None:
        self.workers: list[Worker] = []
        try:
            for _ in range(n):
                self.workers.append(Worker())
        except BaseException:
            self.close()
            raise

    def submit(self, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> None:
        """Queue ``fn(*args, **kwargs)`` on the first worker (run here if it cannot be sent)."""
        if not _picklable(fn, args, kwargs):
            fn(*args, **kwargs)
            return
        self.workers[0].submit(fn, *args, **kwargs)

    def share(self, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> None:
        """Queue ``fn(*args, share=(k, n), **kwargs)`` on worker ``k`` of ``n``: ``fn`` draws
        its figures ``k, k + n, ...`` (see :func:`shared`); all of them here if the job
        cannot be sent (an argument that does not pickle)."""
        if not _picklable(fn, args, kwargs):
            fn(*args, **kwargs)
            return
        n = len(self.workers)
        for k, worker in enumerate(self.workers):
            worker.submit(fn, *args, share=(k, n), **kwargs)

    def wait(self) -> None:
        """Every worker's :meth:`Worker.wait`."""
        for worker in self.workers:
            worker.wait()

    def close(self) -> None:
        """End every worker."""
        for worker in self.workers:
            worker.close()


def _picklable(*parts: Any) -> bool:
    """Whether ``parts`` can be sent to a worker (about 1 ms for a simulation)."""
    import pickle

    try:
        pickle.dumps(parts, protocol=pickle.HIGHEST_PROTOCOL)
    except Exception:  # noqa: BLE001  (any object that does not pickle is drawn here instead)
        return False
    return True


def shared(items: list, share: tuple[int, int] | None) -> list:
    """The items of ``share = (k, n)`` (every n-th from the k-th), all of them for None."""
    return items if share is None else items[share[0]::share[1]]


def workers() -> int:
    """How many workers a command gets: ``QCAR_FIGURE_WORKER`` (``off`` = 0, or a count
    1-4), by default 1: a second one costs its own interpreter and matplotlib's import,
    about 0.8 s of CPU, more than its share of the drawing (measured: design-notes.md)."""
    value = os.environ.get("QCAR_FIGURE_WORKER", "").strip().lower()
    if value == "off":
        return 0
    if value.isdigit():
        return max(0, min(int(value), 4))
    return 1


def start(argv: list[str] | None = None) -> None:
    """Start the worker for this process's command (``sys.argv``), if it draws figures.

    Called by the command line at its entry, before the command's imports; a no-op for
    other commands and for ``--help``. The command takes it with :func:`renderer`; the
    command line ends an unused one (:func:`shutdown`).
    """
    args = sys.argv[1:] if argv is None else argv
    n = workers()
    if not args or args[0] not in COMMANDS or {"-h", "--help"} & set(args) or n == 0:
        return
    try:
        _slot["worker"] = Pool(n)
    except OSError:  # no processes to be had: the command draws in-process
        _slot["worker"] = None


def renderer() -> Pool | Inline:
    """The started worker (taken: a second caller gets :class:`Inline`), else :class:`Inline`."""
    worker, _slot["worker"] = _slot["worker"], None
    return worker if worker is not None else Inline()


def shutdown() -> None:
    """End a worker that no command took (bad input, another command)."""
    worker, _slot["worker"] = _slot["worker"], None
    if worker is not None:
        worker.close()


def _warm() -> None:
    """Import the drawing code and open the fonts once, before the first job arrives."""
    import io

    from . import figures, plots  # noqa: F401  (matplotlib, Agg)

    fig, ax = plots.subplots(figsize=(7, 3.4))
    ax.set_title("warm-up: fonts and glyphs")
    ax.set_xlabel("time t (s)")
    ax.plot([0.0, 1.0], [0.0, 1.0], label="x")
    ax.legend(fontsize=8)
    fig.savefig(io.BytesIO(), format="png")
    plots.release(fig)


#: The worker's program: its pipes' descriptors and the parent's pid are its arguments.
_CHILD = "import sys; from qcar.optimizer.outputs.figureworker import serve; serve(*map(int, sys.argv[1:4]))"


def serve(down: int, up: int, parent_pid: int) -> None:
    """The worker's life: die with the parent, ignore SIGINT, warm up, run jobs in order
    and answer each with ``None`` or the error's one-line text; end when the pipe closes."""
    import signal
    import warnings
    from multiprocessing.connection import Connection

    from ..execution import process

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    process.die_with_parent(parent_pid)
    jobs, answers = Connection(down, writable=False), Connection(up, readable=False)
    # as the command line: NumPy's floating-point warnings are no messages for the user
    warnings.filterwarnings("ignore", r".*(overflow|invalid value|divide by zero|underflow) "
                                      r"encountered", RuntimeWarning)
    try:
        _warm()
    except Exception:  # noqa: BLE001  (a job that needs what failed here fails itself, and says so)
        pass
    while True:
        try:
            job = jobs.recv()
        except (EOFError, OSError):
            return
        if job is None:
            return
        fn, args, kwargs = job
        try:
            fn(*args, **kwargs)
            reply = None
        except BaseException as exc:  # noqa: BLE001  (every failure goes back to the parent)
            reply = f"{type(exc).__name__}: {' '.join(str(exc).split()) or type(exc).__name__}"
        try:
            answers.send(reply)
        except (BrokenPipeError, OSError):
            return
