"""One executor for every parallel run: in this process, local processes or Dask.

Studies hand it their batches (:mod:`optimizer.study.runner`) and Pareto sweeps
their chains of solves (:mod:`optimizer.pareto.sweep`). Local workers are forked,
so they inherit what the parent built before the pool started (a Pareto sweep's
NLP); they ignore Ctrl-C, which the parent handles, and die with the parent. A task may report progress
labels with :func:`report`; the executor relays them to the parent's callback
while it waits.
"""
from __future__ import annotations

import os
import queue
from collections.abc import Callable, Sequence
from functools import partial
from typing import Any

from ..formulation.errors import UsageError
from .process import check_interrupt, worker_init

#: Where :func:`report` sends a label: a queue shared with forked workers, or the
#: parent's own callback when the work runs in this process.
_CHANNEL: dict[str, Any] = {}


def report(label: str) -> None:
    """Send a progress label from a task to the executor's ``progress`` callback."""
    q = _CHANNEL.get("queue")
    if q is not None:
        q.put(label)
    elif _CHANNEL.get("callback") is not None:
        _CHANNEL["callback"](label)


def _indexed(fn: Callable[[Any], Any], item: tuple[int, Any]) -> Any:
    return fn(item[1])


def _fork_context():
    import multiprocessing as mp

    return mp.get_context("fork") if "fork" in mp.get_all_start_methods() else None


class Executor:
    """Local processes (``jobs``), in-process (one job) or a Dask cluster (``scheduler``)."""

    def __init__(self, jobs: int | None = None, scheduler: str | None = None) -> None:
        self.jobs = jobs or os.cpu_count() or 1
        self.scheduler = scheduler
        self.client = None
        if scheduler:
            try:
                from distributed import Client
            except ImportError:
                raise UsageError("--scheduler needs Dask: pip install 'qcar[distributed]'") from None
            try:
                self.client = Client(scheduler, timeout="10s")
            except Exception as exc:
                raise UsageError(f"cannot connect to the Dask scheduler at {scheduler}: "
                                 f"{' '.join(str(exc).split())}") from None

    def describe(self) -> str:
        """Where the work runs, for the progress line."""
        if self.client is not None:
            return f"dask scheduler {self.scheduler}"
        return f"{self.jobs} local process(es)"

    def run(self, fn: Callable[[Any], Any], tasks: Sequence[Any],
            done: Callable[[Any, Any, BaseException | None], None],
            progress: Callable[[str], None] | None = None) -> None:
        r"""Run ``fn(task)`` for every task; call ``done(task, result, error)`` as each
        finishes (``error`` is set, and ``result`` None, when a worker was lost), and
        ``progress(label)`` for every label a task :func:`report`\ s."""
        if not tasks:
            return
        if self.client is not None:
            self._run_dask(fn, tasks, done)
            return
        if self.jobs <= 1 or len(tasks) == 1:
            _CHANNEL.clear()
            _CHANNEL["callback"] = progress
            try:
                for t in tasks:
                    check_interrupt()  # a safe point: a Ctrl-C deferred from a callback stops here
                    done(t, fn(t), None)
            finally:
                _CHANNEL.clear()
            return
        from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

        ctx = _fork_context()
        _CHANNEL.clear()
        if progress is not None and ctx is not None:
            _CHANNEL["queue"] = ctx.Queue()  # set before the workers fork: they inherit it
        # workers leave Ctrl-C to the parent and die with it (kill -9 included)
        pool = ProcessPoolExecutor(max_workers=min(self.jobs, len(tasks)), mp_context=ctx,
                                   initializer=worker_init, initargs=(os.getpid(), True))
        try:
            futures = {pool.submit(fn, t): t for t in tasks}
            pending = set(futures)
            while pending:
                finished, pending = wait(pending, timeout=0.1, return_when=FIRST_COMPLETED)
                check_interrupt()  # a safe point (see optimizer.execution.process)
                self._drain(progress)
                for fut in finished:
                    t = futures[fut]
                    try:
                        res = fut.result()
                    except Exception as exc:  # a killed worker process: the task's work is lost
                        done(t, None, exc)
                        continue
                    done(t, res, None)
            self._drain(progress, wait_s=0.05)  # a worker's last labels may still be in flight
        except BaseException:
            # interrupted (Ctrl-C) or failed here: the workers ignore SIGINT, so stop them
            for proc in list((getattr(pool, "_processes", None) or {}).values()):
                proc.terminate()
            raise
        finally:
            pool.shutdown(wait=False, cancel_futures=True)
            _CHANNEL.clear()

    def map(self, fn: Callable[[Any], Any], tasks: Sequence[Any],
            progress: Callable[[str], None] | None = None) -> list:
        """``[fn(t) for t in tasks]``, run as :meth:`run` runs them; the first error is raised."""
        results: dict[int, Any] = {}
        errors: list[BaseException] = []

        def done(task, result, error):
            if error is not None:
                errors.append(error)
            else:
                results[task[0]] = result

        self.run(partial(_indexed, fn), list(enumerate(tasks)), done, progress)
        if errors:
            raise errors[0]
        return [results[i] for i in range(len(tasks))]

    @staticmethod
    def _drain(progress: Callable[[str], None] | None, wait_s: float = 0.0) -> None:
        """Relay the labels that have arrived (waiting ``wait_s`` for stragglers)."""
        q = _CHANNEL.get("queue")
        while q is not None and progress is not None:
            try:
                progress(q.get(timeout=wait_s) if wait_s else q.get_nowait())
            except queue.Empty:
                return

    def _run_dask(self, fn, tasks, done) -> None:
        from distributed import as_completed

        futures = {self.client.submit(fn, t, pure=False): t for t in tasks}
        try:
            for fut in as_completed(futures):
                check_interrupt()
                t = futures[fut]
                try:
                    res = fut.result()
                except Exception as exc:  # a lost worker: the task's work is missing
                    done(t, None, exc)
                    continue
                done(t, res, None)
        finally:
            self.client.cancel(list(futures))

    def close(self) -> None:
        """Shut the Dask client down, if any."""
        if self.client is not None:
            self.client.close()
